// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// The vocabulary a struct declares its fields with (core/fields.hpp has an example): a factory per
// kind of field (positive, choice, triple, ...) turning an accessor into a declaration, and
// nested() for a struct held by the declaring one.  Firmware-safe: constexpr, noexcept.

#include <cmath>
#include <cstddef>
#include <limits>
#include <span>
#include <string_view>
#include <type_traits>

#include "mobarm/core/field_info.hpp"

namespace mobarm {

/// A field declared beside its struct: its description and how its value is read and written
/// (`Access::get(const P&)`, `Access::set(P&, const FieldValue&)` for the declaring struct P).
template <class Access>
struct LeafField {
  FieldInfo info;  ///< the key is the struct's own name for it
};

/// A struct held by the declaring one: `Ref` returns a reference to it.
template <class Ref>
struct NestedFields {};

/// The declaration vocabulary.  Each factory takes an accessor, a captureless lambda returning a
/// reference into the declaring struct (`[](auto& p) -> auto& { return p.v_max; }`), which is
/// default-constructed where it is called.
namespace fields {

/// An unbounded end of a range.
inline constexpr double kInf = std::numeric_limits<double>::infinity();

/// A number (double).
template <class Ref>
struct RealAccess {
  /// The field's value in `p`.
  template <class P>
  static FieldValue get(const P& p) noexcept {
    FieldValue v;
    v.numbers[0] = Ref{}(p);
    return v;
  }
  /// Writes `v` into `p` (a value check() passed).
  template <class P>
  static void set(P& p, const FieldValue& v) noexcept {
    Ref{}(p) = v.numbers[0];
  }
};
/// A count held in an integer type.
template <class Ref>
struct IntegerAccess {
  /// The field's value in `p`.
  template <class P>
  static FieldValue get(const P& p) noexcept {
    FieldValue v;
    v.numbers[0] = static_cast<double>(Ref{}(p));
    return v;
  }
  /// Writes `v` into `p` (a value check() passed).
  template <class P>
  static void set(P& p, const FieldValue& v) noexcept {
    Ref{}(p) = static_cast<std::remove_cvref_t<decltype(Ref{}(p))>>(v.numbers[0]);
  }
};
/// A number where NaN means "derived"; shown as none.
template <class Ref>
struct OptionalRealAccess {
  /// The field's value in `p`.
  template <class P>
  static FieldValue get(const P& p) noexcept {
    FieldValue v;
    v.numbers[0] = Ref{}(p);
    v.none = std::isnan(v.numbers[0]);
    return v;
  }
  /// Writes `v` into `p` (a value check() passed).
  template <class P>
  static void set(P& p, const FieldValue& v) noexcept {
    Ref{}(p) = v.none ? std::numeric_limits<double>::quiet_NaN() : v.numbers[0];
  }
};
/// A bool.
template <class Ref>
struct FlagAccess {
  /// The field's value in `p`.
  template <class P>
  static FieldValue get(const P& p) noexcept {
    FieldValue v;
    v.flag = Ref{}(p);
    return v;
  }
  /// Writes `v` into `p` (a value check() passed).
  template <class P>
  static void set(P& p, const FieldValue& v) noexcept {
    Ref{}(p) = v.flag;
  }
};
/// An enum whose values count from 0.
template <class Ref>
struct ChoiceAccess {
  /// The field's value in `p`.
  template <class P>
  static FieldValue get(const P& p) noexcept {
    FieldValue v;
    v.choice = static_cast<std::size_t>(Ref{}(p));
    return v;
  }
  /// Writes `v` into `p` (a value check() passed).
  template <class P>
  static void set(P& p, const FieldValue& v) noexcept {
    Ref{}(p) = static_cast<std::remove_cvref_t<decltype(Ref{}(p))>>(v.choice);
  }
};
/// Three numbers (a std::array<double, 3>).
template <class Ref>
struct TripleAccess {
  /// The field's value in `p`.
  template <class P>
  static FieldValue get(const P& p) noexcept {
    FieldValue v;
    v.numbers = Ref{}(p);
    return v;
  }
  /// Writes `v` into `p` (a value check() passed).
  template <class P>
  static void set(P& p, const FieldValue& v) noexcept {
    Ref{}(p) = v.numbers;
  }
};

/// A number in [min, max] (or (min, max] when min_exclusive).
template <class Ref>
constexpr LeafField<RealAccess<Ref>> real(std::string_view key, std::string_view unit, std::string_view description,
                                          std::string_view source, double min, double max, bool min_exclusive,
                                          Ref) noexcept {
  return {{key, unit, description, source, FieldType::kReal, min, max, min_exclusive}};
}
/// A number > 0.
template <class Ref>
constexpr auto positive(std::string_view key, std::string_view unit, std::string_view description,
                        std::string_view source, Ref ref) noexcept {
  return real(key, unit, description, source, 0.0, kInf, true, ref);
}
/// A number >= 0.
template <class Ref>
constexpr auto non_negative(std::string_view key, std::string_view unit, std::string_view description,
                            std::string_view source, Ref ref) noexcept {
  return real(key, unit, description, source, 0.0, kInf, false, ref);
}
/// Any finite number.
template <class Ref>
constexpr auto any(std::string_view key, std::string_view unit, std::string_view description, std::string_view source,
                   Ref ref) noexcept {
  return real(key, unit, description, source, -kInf, kInf, false, ref);
}
/// A positive number or +inf (none).
template <class Ref>
constexpr auto positive_or_inf(std::string_view key, std::string_view unit, std::string_view description,
                               std::string_view source, Ref ref) noexcept {
  auto f = positive(key, unit, description, source, ref);
  f.info.infinity_allowed = true;
  return f;
}
/// A count in [min, max]; the range must fit the integer type.
template <class Ref>
constexpr LeafField<IntegerAccess<Ref>> integer(std::string_view key, std::string_view unit,
                                                std::string_view description, std::string_view source, double min,
                                                double max, Ref) noexcept {
  return {{key, unit, description, source, FieldType::kInteger, min, max}};
}
/// A number above min, or none (NaN in the struct: derived).
template <class Ref>
constexpr LeafField<OptionalRealAccess<Ref>> optional_real(std::string_view key, std::string_view unit,
                                                           std::string_view description, std::string_view source,
                                                           double min, bool min_exclusive, Ref) noexcept {
  return {{key, unit, description, source, FieldType::kOptionalReal, min, kInf, min_exclusive}};
}
/// A bool.
template <class Ref>
constexpr LeafField<FlagAccess<Ref>> flag(std::string_view key, std::string_view description, std::string_view source,
                                          Ref) noexcept {
  return {{key, "", description, source, FieldType::kBool}};
}
/// An enum, one of `choices` (its values' names, in order).
template <class Ref>
constexpr LeafField<ChoiceAccess<Ref>> choice(std::string_view key, std::string_view description,
                                              std::string_view source, std::span<const std::string_view> choices,
                                              Ref) noexcept {
  FieldInfo info{key, "", description, source, FieldType::kChoice};
  info.choices = choices;
  return {info};
}
/// Three finite numbers.
template <class Ref>
constexpr LeafField<TripleAccess<Ref>> triple(std::string_view key, std::string_view unit, std::string_view description,
                                              std::string_view source, Ref) noexcept {
  return {{key, unit, description, source, FieldType::kTriple}};
}
/// A field whose reading and writing `Access` spells out (a value derived when unset).
template <class Access>
constexpr LeafField<Access> custom(FieldInfo info) noexcept {
  return {info};
}
/// The struct `Ref` returns, its fields under its own kTable name.
template <class Ref>
constexpr NestedFields<Ref> nested(Ref) noexcept {
  return {};
}

}  // namespace fields

}  // namespace mobarm
