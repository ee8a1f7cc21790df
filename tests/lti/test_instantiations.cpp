// SPDX-License-Identifier: BSD-3-Clause
// Every public class template is instantiated for float and double so that members no test calls
// still compile, in both precisions the library supports.
#include "mobarm/lti/delay_line.hpp"
#include "mobarm/lti/discrete_plant.hpp"
#include "mobarm/lti/series.hpp"
#include "mobarm/robot/servo_plant.hpp"
#include "mobarm/robot/wheel_plant.hpp"

#include <catch2/catch.hpp>

namespace mobarm::lti {
template class DiscretePlant<double, 1, 1, 1>;
template class DiscretePlant<float, 1, 1, 1>;
template class DiscretePlant<double, 2, 1, 1>;
template class DiscretePlant<float, 2, 1, 1>;
template class DiscretePlant<double, 6, 1, 1>;
template class DiscretePlant<float, 6, 1, 1>;
template class DiscretePlant<double, 3, 2, 2>;
template class DiscretePlant<float, 3, 2, 2>;
template class DelayLine<double, 128>;
template class DelayLine<float, 128>;
template class DelayLine<float, 0>;
template class Series<DiscretePlant<float, 1, 1, 1>, DelayLine<float, 256>>;
template class Series<DiscretePlant<double, 1, 1, 1>, DelayLine<double, 256>>;
template struct StateSpace<10, 1, 1>;
template struct DiscreteStateSpace<10, 1, 1>;
}  // namespace mobarm::lti

TEST_CASE("float and double instantiations compile", "[lti][instantiation]") {
  CHECK(mobarm::lti::DelayLine<float, 128>::kCapacity == 128);
}
