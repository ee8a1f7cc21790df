// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// What a scenario field is: one number (a field declared beside its struct, core/fields.hpp, under
// its dotted scenario key) or a list of rows.  Firmware-safe: constexpr data, noexcept accessors.

#include <cstddef>
#include <cstdint>
#include <span>
#include <string_view>

#include "mobarm/core/error.hpp"
#include "mobarm/core/fields.hpp"
#include "mobarm/robot/scenario.hpp"

namespace mobarm::robot {

using mobarm::FieldType;
using mobarm::FieldValue;

/// One scalar scenario field: key, unit, description, valid range and accessors, declared beside its
/// struct (core/fields.hpp) and composed into the scenario's dotted keys.
using ScenarioField = DeclaredField<Scenario>;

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
