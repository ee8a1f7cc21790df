// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// A run's signals as one contiguous column per signal (host only: the columns grow).  Its columns,
// their element types and their CSV labels all come from robot::signal_fields, so a new signal
// appears here, in the CSV and in Python without an edit.  Python views the columns as numpy
// arrays without copying.

#include <charconv>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <string>
#include <system_error>
#include <tuple>
#include <type_traits>
#include <utility>
#include <vector>

#include "mobarm/core/error.hpp"
#include "mobarm/robot/signals.hpp"

namespace mobarm::host {

/// The type a column stores for a field: the element type, enums as their underlying integer.
namespace detail {
template <class T, bool = std::is_enum_v<T>>
struct Stored {
  using type = T;
};
template <class T>
struct Stored<T, true> {
  using type = std::underlying_type_t<T>;
};
}  // namespace detail
/// The type a column stores for `Field`: the signal's element type, an enum as its underlying integer.
template <class Field>
using signal_storage_t = typename detail::Stored<robot::signal_element_t<Field>>::type;

/// Default ceiling of a recording's memory [bytes] (raise it explicitly for longer recordings).
inline constexpr double kDefaultMaxRecordBytes = 4.0 * 1024 * 1024 * 1024;

template <typename Scalar>
/// A run's signals as one growing column per signal, for the CSV, the NPZ and Python (see the file's header).
class SignalTable {
 public:
  /// Bytes one recorded row takes.
  [[nodiscard]] static constexpr std::size_t bytes_per_row() noexcept {
    std::size_t n = 0;
    robot::for_each_signal<Scalar>([&](const auto& f) {
      using F = std::remove_cvref_t<decltype(f)>;
      n += robot::signal_width_v<F> * sizeof(signal_storage_t<F>);
    });
    return n;
  }

  /// Rows for `ticks` at `decimation`, or an error naming `decimation` when they would need more
  /// than `max_bytes` (checked before anything runs or is written).
  [[nodiscard]] static Expected<std::size_t> plan_rows(std::int64_t ticks, std::int64_t decimation,
                                                       double max_bytes = kDefaultMaxRecordBytes) noexcept {
    if (decimation <= 0) return Error{ErrorCode::kNotPositive, "decimation", double(decimation)};
    const std::int64_t rows = ticks / decimation + (ticks % decimation != 0);
    const double bytes = double(rows) * double(bytes_per_row());
    if (!(bytes <= max_bytes))
      return Error{ErrorCode::kOutOfRange, "recording size [bytes] (raise decimation or max_record_bytes)", bytes, 0.0,
                   max_bytes};
    return static_cast<std::size_t>(rows);
  }

  /// The per-tick record a row is taken from.
  using Record = robot::Signals<Scalar>;
  /// The signal schema (robot::signal_fields) the columns follow.
  using Fields = decltype(robot::signal_fields<Scalar>());
  static constexpr std::size_t kSignals = std::tuple_size_v<Fields>;  ///< the number of signals (columns)

  /// Reserves room for `rows` rows in every column.
  void reserve(std::size_t rows) {
    each([&](const auto& field, auto& column) { column.reserve(rows * width(field)); });
  }

  /// Appends one record as a row.
  void append(const Record& r) {
    each([&](const auto& field, auto& column) {
      for (std::size_t i = 0; i < width(field); ++i)
        column.push_back(static_cast<typename std::remove_cvref_t<decltype(column)>::value_type>(
            robot::signal_component(field, r, i)));
    });
    ++rows_;
  }

  /// The number of rows.
  [[nodiscard]] std::size_t rows() const noexcept { return rows_; }

  /// Calls f(field, column) for every signal; column is a std::vector of signal_storage_t.
  template <class F>
  void for_each_column(F&& f) const {
    [&]<std::size_t... I>(std::index_sequence<I...>) { (f(std::get<I>(fields_), std::get<I>(columns_)), ...); }
    (std::make_index_sequence<kSignals>{});
  }

  /// One row per record, one column per component, labelled with its unit; numbers in the shortest
  /// form that reads back to the same double, so the file round-trips exactly.  Written to a
  /// temporary file beside `path` and renamed: the file is whole or absent.  Returns an error text
  /// ("" on success).
  [[nodiscard]] std::string write_csv(const std::filesystem::path& path) const {
    const std::filesystem::path partial = path.string() + ".partial";
    std::FILE* out = std::fopen(partial.c_str(), "w");
    if (!out) return "cannot write '" + partial.string() + "'";
    std::string line;
    bool first = true;
    for_each_column([&](const auto& field, const auto&) {
      for (std::size_t i = 0; i < width(field); ++i) {
        line += first ? "" : ",";
        line += field.labels[i];
        first = false;
      }
    });
    line += '\n';
    bool ok = std::fputs(line.c_str(), out) >= 0;
    char number[32];
    for (std::size_t row = 0; row < rows_ && ok; ++row) {
      line.clear();
      first = true;
      for_each_column([&](const auto& field, const auto& column) {
        const std::size_t w = width(field);
        for (std::size_t i = 0; i < w; ++i) {
          const auto value = column[row * w + i];
          std::to_chars_result r;
          if constexpr (std::is_floating_point_v<std::remove_cvref_t<decltype(value)>>) {
            r = std::to_chars(number, number + sizeof number, static_cast<double>(value));
          } else {
            r = std::to_chars(number, number + sizeof number, static_cast<std::uint64_t>(value));
          }
          line += first ? "" : ",";
          line.append(number, r.ptr);
          first = false;
        }
      });
      line += '\n';
      ok = std::fputs(line.c_str(), out) >= 0;
    }
    ok = (std::fclose(out) == 0) && ok;
    std::error_code ec;
    if (ok) std::filesystem::rename(partial, path, ec);
    if (!ok || ec) {
      std::filesystem::remove(partial, ec);
      return "cannot write '" + path.string() + "'";
    }
    return "";
  }

 private:
  template <class Field>
  static constexpr std::size_t width(const Field&) noexcept {
    return robot::signal_width_v<Field>;
  }
  template <class F>
  void each(F&& f) {
    [&]<std::size_t... I>(std::index_sequence<I...>) { (f(std::get<I>(fields_), std::get<I>(columns_)), ...); }
    (std::make_index_sequence<kSignals>{});
  }
  template <class Tuple>
  struct ColumnsOf;
  template <class... F>
  struct ColumnsOf<std::tuple<F...>> {
    using type = std::tuple<std::vector<signal_storage_t<F>>...>;
  };

  static constexpr Fields fields_ = robot::signal_fields<Scalar>();
  typename ColumnsOf<Fields>::type columns_;
  std::size_t rows_ = 0;
};

}  // namespace mobarm::host
