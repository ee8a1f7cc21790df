// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// Series composition of two discrete blocks: y = second.step(first.step(u)).
//
// Any two blocks with `Scalar`, `step()` and `reset()` compose, for example the servo of eq. 16 as
// "first-order plant then 128-sample delay line".  The composition is itself a block, so chains
// nest.  For two continuous state spaces use lti::series() instead and discretize the result:
// ZOH of a series connection is not the series of the ZOHs.

#include <utility>

namespace mobarm::lti {

template <class First, class Second>
/// Series composition of two discrete blocks: y = second.step(first.step(u)) (see the file's header).
class Series {
 public:
  /// Arithmetic type (the first block's).
  using Scalar = typename First::Scalar;

  /// The composition of `first` then `second`.
  Series(First first, Second second) noexcept : first_(std::move(first)), second_(std::move(second)) {}
  /// `first`, then a second block built in place from `args` (a delay line is too large to pass).
  template <class... Args>
  Series(First first, std::in_place_t, Args&&... args) noexcept
      : first_(std::move(first)), second_(std::forward<Args>(args)...) {}

  template <class Input>
  /// One sample through both blocks.
  auto step(const Input& u) noexcept {
    return second_.step(first_.step(u));
  }
  /// Resets both blocks.
  void reset() noexcept {
    first_.reset();
    second_.reset();
  }
  /// The first block.
  [[nodiscard]] First& first() noexcept { return first_; }
  /// The first block.
  [[nodiscard]] const First& first() const noexcept { return first_; }
  /// The second block.
  [[nodiscard]] Second& second() noexcept { return second_; }
  /// The second block.
  [[nodiscard]] const Second& second() const noexcept { return second_; }

 private:
  First first_;
  Second second_;
};

}  // namespace mobarm::lti
