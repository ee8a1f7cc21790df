// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// Fields declared beside the struct that holds them, in the manner of Drake's Serialize visitors:
//
//   struct SupervisorParameters {
//     double dwell_s = 1.0;
//     template <class Visit>
//     static constexpr void fields(Visit visit) noexcept {
//       using namespace mobarm::fields;
//       visit(positive("dwell_s", "s", "fixed-dwell time", "model Q6",
//                      [](auto& p) -> auto& { return p.dwell_s; }));
//     }
//   };
//
// A struct that holds another declares it with `nested(ref)`: its fields then appear under the
// nested struct's `kTable` name ("base", "sensors" then "encoder"), and a struct whose kTable is
// empty is flattened into its parent.  From the declarations, for any root type:
//   declared_fields<Root>   every leaf with its dotted key (static storage), unit, range and accessors;
//   check_declared(root)    every single-field check (range, finiteness, whole numbers), keys relative
//                           to the root and starting with the root's own kTable, then each struct's
//                           hand-written cross-field rules (`check_relations()`), their errors renamed
//                           to the composed key (or scoped by the struct's prefix when they name
//                           something that is not a field, such as "home[theta1]").
// Firmware-safe: constexpr tables of function pointers, noexcept, no allocation.

#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string_view>
#include <type_traits>
#include <utility>

#include "mobarm/core/error.hpp"
#include "mobarm/core/field_declarations.hpp"
#include "mobarm/core/field_info.hpp"

namespace mobarm {

namespace field_detail {

/// Two accessors in a row (outer, then inner), itself an accessor.
template <class Outer, class Inner>
struct Then {
  template <class T>
  constexpr auto& operator()(T& t) const noexcept {
    return Inner{}(Outer{}(t));
  }
};
/// The root itself.
struct Identity {
  template <class T>
  constexpr T& operator()(T& t) const noexcept {
    return t;
  }
};

/// A struct's table name: its kTable, or empty (flattened into its parent).
template <class T>
constexpr std::string_view table_name() noexcept {
  if constexpr (requires { T::kTable; })
    return T::kTable;
  else
    return {};
}

/// A dotted prefix being composed during a walk.
struct Prefix {
  std::array<char, 96> text{};
  std::size_t size = 0;
  /// `prefix.name`, `name` or `prefix` (for an empty name or prefix).
  [[nodiscard]] constexpr Prefix joined(std::string_view name) const noexcept {
    Prefix p = *this;
    if (name.empty()) return p;
    if (p.size > 0) p.text[p.size++] = '.';
    for (char c : name) p.text[p.size++] = c;
    return p;
  }
  [[nodiscard]] constexpr std::string_view view() const noexcept { return {text.data(), size}; }
};

template <class T>
using NestedType = std::remove_cvref_t<T>;

template <class T, class Path, class Visitor>
constexpr void walk(Visitor& v, const Prefix& prefix);

/// What T::fields() calls for each declaration: a leaf goes to the visitor under its composed
/// key, a nested struct is walked under its table's name.
template <class T, class Path, class Visitor>
struct VisitDeclaration {
  Visitor& v;
  const Prefix& prefix;
  template <class Access>
  constexpr void operator()(const LeafField<Access>& d) const noexcept {
    v.template leaf<Path, Access>(prefix.joined(d.info.key), d.info);
  }
  template <class Ref>
  constexpr void operator()(const NestedFields<Ref>&) const noexcept {
    using Child = NestedType<decltype(Ref{}(std::declval<T&>()))>;
    walk<Child, Then<Path, Ref>>(v, prefix.joined(table_name<Child>()));
  }
};

/// Calls v.template leaf<Path, Access>(prefix, info) for every leaf under T (pre-order) and
/// v.template node<Path, Struct>(prefix) for every struct under T after its leaves' (post-order),
/// T itself last.
template <class T, class Path, class Visitor>
constexpr void walk(Visitor& v, const Prefix& prefix) {
  T::fields(VisitDeclaration<T, Path, Visitor>{v, prefix});
  v.template node<Path, T>(prefix);
}
}  // namespace field_detail

/// A field of Root: what it is, under its dotted key relative to Root, and how to read and write it.
template <class Root>
struct DeclaredField : FieldInfo {
  FieldValue (*get)(const Root&) noexcept = nullptr;  ///< reads the field
  /// writes the field (after check())
  void (*set)(Root&, const FieldValue&) noexcept = nullptr;
};

/// A struct under Root (Root itself last): its dotted prefix and its cross-field rules.
template <class Root>
struct DeclaredStruct {
  std::string_view prefix;                                            ///< its fields' common key prefix
  std::optional<Error> (*relations)(const Root&) noexcept = nullptr;  ///< its check_relations(), if any
};

namespace field_detail {

template <class Path, class Access, class Root>
FieldValue get_through(const Root& r) noexcept {
  return Access::get(Path{}(r));
}
template <class Path, class Access, class Root>
void set_through(Root& r, const FieldValue& v) noexcept {
  Access::set(Path{}(r), v);
}
template <class Path, class T, class Root>
std::optional<Error> relations_through(const Root& r) noexcept {
  if constexpr (requires(const T& t) { t.check_relations(); })
    return static_cast<const T&>(Path{}(r)).check_relations();
  else
    return std::nullopt;
}

/// One walk of Root's declarations, three uses: it counts the leaves, the structs and the
/// characters of their keys; with `text` it writes every key and prefix, NUL-terminated, in walk
/// order; with `leaves` and `nodes` it fills the tables, pointing each key into `keys`.  One
/// visitor type keeps the walk's instantiations to one per root.
template <class Root>
struct Walker {
  /// What a walk does besides counting.  A flag, not a test of the pointers: a sanitizer build
  /// makes comparing a static object's address with null no constant expression.
  enum class Mode : std::uint8_t { kMeasure, kWriteText, kFillTables };
  std::size_t leaf_count = 0, node_count = 0, chars = 0;
  Mode mode = Mode::kMeasure;
  char* text = nullptr;
  const char* keys = nullptr;
  DeclaredField<Root>* leaves = nullptr;
  DeclaredStruct<Root>* nodes = nullptr;

  constexpr std::string_view put(const Prefix& p) noexcept {
    if (mode == Mode::kWriteText) {
      for (std::size_t i = 0; i < p.size; ++i) text[chars + i] = p.text[i];
      text[chars + p.size] = '\0';
    }
    const std::string_view key =
        mode == Mode::kFillTables ? std::string_view(keys + chars, p.size) : std::string_view{};
    chars += p.size + 1;
    return key;
  }
  template <class Path, class Access>
  constexpr void leaf(const Prefix& key, const FieldInfo& info) noexcept {
    const std::string_view composed = put(key);
    if (mode == Mode::kFillTables) {
      DeclaredField<Root> f{info};
      f.key = composed;
      f.get = &get_through<Path, Access, Root>;
      f.set = &set_through<Path, Access, Root>;
      leaves[leaf_count] = f;
    }
    ++leaf_count;
  }
  template <class Path, class T>
  constexpr void node(const Prefix& prefix) noexcept {
    const std::string_view composed = put(prefix);
    if (mode == Mode::kFillTables)
      nodes[node_count] = DeclaredStruct<Root>{composed, &relations_through<Path, T, Root>};
    ++node_count;
  }
};
template <class Root>
constexpr void walk_root(Walker<Root>& w) {
  walk<Root, Identity>(w, Prefix{}.joined(table_name<Root>()));
}
template <class Root>
inline constexpr Walker<Root> kMeasure = [] {
  Walker<Root> w;
  walk_root(w);
  Walker<Root> counts;
  counts.leaf_count = w.leaf_count;
  counts.node_count = w.node_count;
  counts.chars = w.chars;
  return counts;
}();
/// Every composed key of Root, in static storage (what Error::parameter points into).
template <class Root>
inline constexpr auto kKeyText = [] {
  std::array<char, kMeasure<Root>.chars> text{};
  Walker<Root> w;
  w.mode = Walker<Root>::Mode::kWriteText;
  w.text = text.data();
  walk_root(w);
  return text;
}();
/// Root's leaves and structs.
template <class Root>
struct Tables {
  std::array<DeclaredField<Root>, kMeasure<Root>.leaf_count> leaves{};
  std::array<DeclaredStruct<Root>, kMeasure<Root>.node_count> nodes{};
};
template <class Root>
inline constexpr auto kTables = [] {
  Tables<Root> t;
  Walker<Root> w;
  w.mode = Walker<Root>::Mode::kFillTables;
  w.keys = kKeyText<Root>.data();
  w.leaves = t.leaves.data();
  w.nodes = t.nodes.data();
  walk_root(w);
  return t;
}();

}  // namespace field_detail

/// Every field under Root, in declaration order, keys relative to Root (starting with Root's kTable).
template <class Root>
inline constexpr const auto& declared_fields = field_detail::kTables<Root>.leaves;
/// Every struct under Root, each after the structs it holds, Root last.
template <class Root>
inline constexpr const auto& declared_structs = field_detail::kTables<Root>.nodes;

/// The field of Root whose dotted key is `key`, or nullptr.
template <class Root>
[[nodiscard]] constexpr const DeclaredField<Root>* find_declared(std::string_view key) noexcept {
  for (const auto& f : declared_fields<Root>)
    if (f.key == key) return &f;
  return nullptr;
}

namespace field_detail {
/// Whether `key` is `prefix.name` (or `name` under an empty prefix).
constexpr bool is_joined(std::string_view key, std::string_view prefix, std::string_view name) noexcept {
  if (prefix.empty()) return key == name;
  return key.size() == prefix.size() + 1 + name.size() && key.starts_with(prefix) && key[prefix.size()] == '.' &&
         key.ends_with(name);
}
void not_a_declared_field();  // not constexpr: calling it makes declared_key's use ill-formed
}  // namespace field_detail

/// The composed key of Root's own field `name` ("encoder.timeout_s" for "timeout_s"), in static
/// storage; a name Root does not declare does not compile.
template <class Root>
consteval const char* declared_key(std::string_view name) {
  for (const auto& f : declared_fields<Root>)
    if (field_detail::is_joined(f.key, field_detail::table_name<Root>(), name)) return f.key.data();
  field_detail::not_a_declared_field();
  return "";
}

/// `e`, raised by the struct at `prefix` under Root, as seen from Root: a name that is a field
/// there gets its composed key, any other name (or a name already scoped) that prefix as its scope;
/// every string it points to is static.
template <class Root>
[[nodiscard]] constexpr Error composed_error(Error e, std::string_view prefix) noexcept {
  if (prefix.empty()) return e;
  if (*e.scope != '\0') {
    for (const auto& s : declared_structs<Root>)
      if (field_detail::is_joined(s.prefix, prefix, e.scope)) {
        e.scope = s.prefix.data();
        return e;
      }
    return e;
  }
  for (const auto& f : declared_fields<Root>)
    if (field_detail::is_joined(f.key, prefix, e.parameter)) {
      e.parameter = f.key.data();
      return e;
    }
  for (const auto& s : declared_structs<Root>)
    if (s.prefix == prefix) {
      e.scope = s.prefix.data();
      return e;
    }
  return e;
}

/// Every single-field check of `root` (its declared ranges), then every struct's cross-field rules,
/// nested structs first: the first failure, named by its key relative to Root.
template <class Root>
[[nodiscard]] std::optional<Error> check_declared(const Root& root) noexcept {
  for (const auto& f : declared_fields<Root>)
    if (auto e = f.check(f.get(root))) return e;
  for (const auto& s : declared_structs<Root>)
    if (auto e = s.relations(root)) return composed_error<Root>(*e, s.prefix);
  return std::nullopt;
}

}  // namespace mobarm
