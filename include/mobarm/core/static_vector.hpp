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
class StaticVector {
 public:
  static constexpr std::size_t kCapacity = Capacity;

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
  constexpr void clear() noexcept {
    size_ = 0;
    overflowed_ = false;
  }

  [[nodiscard]] constexpr std::size_t size() const noexcept { return size_; }
  [[nodiscard]] constexpr bool empty() const noexcept { return size_ == 0; }
  [[nodiscard]] constexpr bool overflowed() const noexcept { return overflowed_; }
  [[nodiscard]] constexpr T& operator[](std::size_t i) noexcept { return items_[i]; }
  [[nodiscard]] constexpr const T& operator[](std::size_t i) const noexcept { return items_[i]; }
  [[nodiscard]] constexpr const T& back() const noexcept { return items_[size_ - 1]; }
  [[nodiscard]] constexpr T* begin() noexcept { return items_.data(); }
  [[nodiscard]] constexpr T* end() noexcept { return items_.data() + size_; }
  [[nodiscard]] constexpr const T* begin() const noexcept { return items_.data(); }
  [[nodiscard]] constexpr const T* end() const noexcept { return items_.data() + size_; }
  [[nodiscard]] constexpr std::span<const T> span() const noexcept { return {items_.data(), size_}; }

 private:
  std::array<T, Capacity> items_{};
  std::size_t size_ = 0;
  bool overflowed_ = false;
};

}  // namespace mobarm
