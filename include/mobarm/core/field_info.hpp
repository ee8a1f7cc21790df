// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// What a declared field is, without how to reach it: its type, its value whatever the type, and
// its key, unit, description, source and valid range with the check they make
// (core/fields.hpp composes declared fields into a struct's table).  Firmware-safe.

#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <optional>
#include <span>
#include <string_view>

#include "mobarm/core/error.hpp"

namespace mobarm {

/// How a declared field's value is stored and checked.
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

/// What a field is, without how to reach it: key, unit, description, source and valid range.
struct FieldInfo {
  std::string_view key;                                   ///< the key (dotted once composed: `base.v_max`)
  std::string_view unit;                                  ///< its unit
  std::string_view description;                           ///< what it means
  std::string_view source;                                ///< where the default comes from (docs/model.md sections)
  FieldType type = FieldType::kReal;                      ///< how its value is stored and checked
  double min = -std::numeric_limits<double>::infinity();  ///< valid range of each number
  double max = std::numeric_limits<double>::infinity();   ///< upper end of the valid range
  bool min_exclusive = false;                             ///< (min, max] instead of [min, max]
  bool infinity_allowed = false;                          ///< +inf is a value ("none"), not an error
  std::span<const std::string_view> choices{};            ///< the names of a kChoice field's values

  /// The value's range check, or the error naming the key (which must be NUL-terminated).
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
      if (!min_exclusive && min == 0.0 && max == std::numeric_limits<double>::infinity() && x < 0.0)
        return Error{ErrorCode::kNegative, key.data(), x};
      if (!(min_exclusive ? x > min : x >= min) || !(x <= max))
        return Error{ErrorCode::kOutOfRange, key.data(), x, min, max};
    }
    return std::nullopt;
  }
};

}  // namespace mobarm
