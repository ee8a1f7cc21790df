// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// What a scenario field is: its type, its value whatever the type, and its declaration (key, unit,
// description, source, range and accessors), for one number or for a list of rows.  The fields
// themselves are robot/scenario_schema.hpp's.  Firmware-safe: constexpr data, noexcept accessors.

#include <cstddef>
#include <cstdint>
#include <span>
#include <string_view>

#include "mobarm/core/error.hpp"
#include "mobarm/robot/scenario.hpp"

namespace mobarm::robot {

/// How a scenario field's value is stored and checked.
enum class FieldType : std::uint8_t {
  kReal,          ///< a number
  kOptionalReal,  ///< a number, or none: derived (stored as NaN)
  kBool,
  kChoice,   ///< one of `choices` (an enum)
  kTriple,   ///< three numbers
  kGain,     ///< one member of an optional PI gain pair; none: derived by the tuning rule
  kInteger,  ///< a whole number (a count), in [min, max]
};

/// A field's value, whatever its type.
struct FieldValue {
  std::array<double, 3> numbers{};  ///< kReal, kOptionalReal, kGain: [0]; kTriple: all three
  bool flag = false;                ///< kBool
  std::size_t choice = 0;           ///< kChoice: index into `choices`
  bool none = false;                ///< kOptionalReal, kGain: derived
};

/// One scalar scenario field: key, unit, description, valid range and accessors, declared once for the TOML
/// loader, the CLI, Python and the FMU.
struct ScenarioField {
  std::string_view key;                                   ///< the dotted key (`base.v_max`)
  std::string_view unit;                                  ///< its unit
  std::string_view description;                           ///< what it means
  std::string_view source;                                ///< where the default comes from (docs/model.md sections)
  FieldType type;                                         ///< how its value is stored and checked
  double min = -std::numeric_limits<double>::infinity();  ///< valid range of each number
  double max = std::numeric_limits<double>::infinity();   ///< upper end of the valid range
  bool min_exclusive = false;                             ///< (min, max] instead of [min, max]
  bool infinity_allowed = false;                          ///< +inf is a value ("none"), not an error
  std::span<const std::string_view> choices{};            ///< the names of a kChoice field's values
  FieldValue (*get)(const Scenario&) noexcept = nullptr;  ///< reads the field from a scenario
  /// writes the field into a scenario (after check())
  void (*set)(Scenario&, const FieldValue&) noexcept = nullptr;

  /// The value's range check, or the error naming the key.
  [[nodiscard]] std::optional<Error> check(const FieldValue& v) const noexcept {
    if (type == FieldType::kBool) return std::nullopt;
    if (type == FieldType::kChoice) {
      if (v.choice >= choices.size())
        return Error{ErrorCode::kOutOfRange, key.data(), double(v.choice), 0.0, double(choices.size() - 1)};
      return std::nullopt;
    }
    if (v.none && (type == FieldType::kOptionalReal || type == FieldType::kGain)) return std::nullopt;
    if (type == FieldType::kInteger) {
      const double x = v.numbers[0];
      if (!std::isfinite(x)) return Error{ErrorCode::kNonFinite, key.data(), x};
      if (x != std::floor(x)) return Error{ErrorCode::kNotWhole, key.data(), x};
      if (!(x >= min && x <= max)) return Error{ErrorCode::kOutOfRange, key.data(), x, min, max};
      return std::nullopt;
    }
    const int n = type == FieldType::kTriple ? 3 : 1;
    for (int i = 0; i < n; ++i) {
      const double x = v.numbers[i];
      if (std::isinf(x) && x > 0 && infinity_allowed) continue;
      if (!std::isfinite(x)) return Error{ErrorCode::kNonFinite, key.data(), x};
      if (min_exclusive && min == 0.0 && !(x > 0.0)) return Error{ErrorCode::kNotPositive, key.data(), x};
      if (!(min_exclusive ? x > min : x >= min) || !(x <= max))
        return Error{ErrorCode::kOutOfRange, key.data(), x, min, max};
    }
    return std::nullopt;
  }
};

/// The most numbers a list row holds (an arc_centre segment: its kind and seven numbers).
inline constexpr std::size_t kMaxListWidth = 1 + control::kMaxSegmentValues;

/// A list field: rows of `width` numbers (the last optional when `last_optional`).  A list with
/// `kinds` has a kind's name as each row's first element (stored as its index) and as many
/// numbers after it as that kind takes (the rest of the row NaN).
struct ScenarioList {
  std::string_view key;          ///< the key (`waypoints`)
  std::string_view unit;         ///< the unit of the numbers
  std::string_view description;  ///< what a row means
  std::string_view source;       ///< where the default comes from
  std::size_t width;             ///< numbers per row
  bool last_optional;            ///< whether the last number of a row may be left out
  std::size_t capacity;          ///< the most rows
  /// Rows in `s`.
  std::size_t (*size)(const Scenario&) noexcept;
  /// Row `i` into `out` (width numbers; an absent optional last one as NaN).
  void (*row)(const Scenario&, std::size_t i, double* out) noexcept;
  /// Removes every row.
  void (*clear)(Scenario&) noexcept;
  /// Appends a row of `width` numbers.
  void (*append)(Scenario&, const double* row) noexcept;
  /// The kinds a row's first element names (empty: every element is a number).
  std::span<const control::PathSegmentKindInfo> kinds{};
};

}  // namespace mobarm::robot
