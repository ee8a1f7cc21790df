// SPDX-License-Identifier: BSD-3-Clause
// c2d at the sizes the robot's plants use (MOBARM_DISCRETIZED_SIZES), compiled once for every
// target of this project that links mobarm_discretize (see include/mobarm/lti/discretize.hpp).
#include "mobarm/lti/discretize.hpp"

namespace mobarm::lti {

#define MOBARM_DISCRETIZE_INSTANCE(n)                                                                             \
  template Expected<DiscreteStateSpace<n, 1, 1>> c2d<n, 1, 1>(const StateSpace<n, 1, 1>&, double, Discretization, \
                                                              double) noexcept;
MOBARM_DISCRETIZED_SIZES(MOBARM_DISCRETIZE_INSTANCE)
#undef MOBARM_DISCRETIZE_INSTANCE

}  // namespace mobarm::lti
