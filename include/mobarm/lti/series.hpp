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
class Series {
 public:
  using Scalar = typename First::Scalar;

  Series(First first, Second second) noexcept
      : first_(std::move(first)), second_(std::move(second)) {}

  template <class Input>
  auto step(const Input& u) noexcept {
    return second_.step(first_.step(u));
  }
  void reset() noexcept {
    first_.reset();
    second_.reset();
  }
  [[nodiscard]] First& first() noexcept { return first_; }
  [[nodiscard]] const First& first() const noexcept { return first_; }
  [[nodiscard]] Second& second() noexcept { return second_; }
  [[nodiscard]] const Second& second() const noexcept { return second_; }

 private:
  First first_;
  Second second_;
};

}  // namespace mobarm::lti
