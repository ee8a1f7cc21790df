// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// A vector with compile-time capacity and no heap: the container for waypoints, arm targets and
// pushes, so a whole scenario is a plain value a firmware image can hold statically.

#include <array>
#include <cstddef>
#include <initializer_list>
#include <span>

namespace mobarm {

template <class T, std::size_t Capacity>
/// A vector with compile-time capacity and no heap allocation (waypoints, arm targets, pushes): a scenario
/// stays a plain value.
class StaticVector {
 public:
  static constexpr std::size_t kCapacity = Capacity;  ///< the most elements it holds

  constexpr StaticVector() noexcept = default;
  /// Keeps the first `Capacity` elements; `overflowed()` tells whether any were dropped.
  constexpr StaticVector(std::initializer_list<T> items) noexcept {
    for (const T& item : items) push_back(item);
  }

  /// False (and nothing stored) when full.
  constexpr bool push_back(const T& item) noexcept {
    if (size_ == Capacity) {
      overflowed_ = true;
      return false;
    }
    items_[size_++] = item;
    return true;
  }
  /// Keeps the first `n` elements (all of them when n >= size()).
  constexpr void truncate(std::size_t n) noexcept {
    if (n < size_) size_ = n;
  }
  /// Removes every element and the overflow flag.
  constexpr void clear() noexcept {
    size_ = 0;
    overflowed_ = false;
  }

  /// The number of elements.
  [[nodiscard]] constexpr std::size_t size() const noexcept { return size_; }
  /// True when it holds no element.
  [[nodiscard]] constexpr bool empty() const noexcept { return size_ == 0; }
  /// True when a push_back (or the initialiser list) dropped an element because it was full.
  [[nodiscard]] constexpr bool overflowed() const noexcept { return overflowed_; }
  /// Element `i`. Precondition: i < size().
  [[nodiscard]] constexpr T& operator[](std::size_t i) noexcept { return items_[i]; }
  /// Element `i`. Precondition: i < size().
  [[nodiscard]] constexpr const T& operator[](std::size_t i) const noexcept { return items_[i]; }
  /// The last element. Precondition: !empty().
  [[nodiscard]] constexpr const T& back() const noexcept { return items_[size_ - 1]; }
  /// Iterator to the first element.
  [[nodiscard]] constexpr T* begin() noexcept { return items_.data(); }
  /// Iterator past the last element.
  [[nodiscard]] constexpr T* end() noexcept { return items_.data() + size_; }
  /// Iterator to the first element.
  [[nodiscard]] constexpr const T* begin() const noexcept { return items_.data(); }
  /// Iterator past the last element.
  [[nodiscard]] constexpr const T* end() const noexcept { return items_.data() + size_; }
  /// The elements as a span.
  [[nodiscard]] constexpr std::span<const T> span() const noexcept { return {items_.data(), size_}; }

 private:
  std::array<T, Capacity> items_{};
  std::size_t size_ = 0;
  bool overflowed_ = false;
};

}  // namespace mobarm
