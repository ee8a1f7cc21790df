// SPDX-License-Identifier: BSD-3-Clause
// The plant's record schemas (plant_input_fields, plant_output_fields): every component of
// PlantInputs and PlantOutputs read exactly once, in memory order, which is what the Python
// bindings' zero-copy views and the batched plant's per-robot records rely on.
#include <catch2/catch.hpp>

#include <cstring>
#include <set>
#include <string>
#include <vector>

#include "mobarm/robot/batched/batched_plant.hpp"
#include "mobarm/robot/robot_plant.hpp"

using mobarm::robot::PlantInputs;
using mobarm::robot::PlantOutputs;

namespace {

/// The record's memory as doubles, each component set to its own index first.
template <class Record>
std::vector<double> numbered(Record& r) {
  std::vector<double> memory(sizeof(Record) / sizeof(double));
  for (std::size_t i = 0; i < memory.size(); ++i) memory[i] = double(i);
  std::memcpy(static_cast<void*>(&r), memory.data(), sizeof(Record));
  return memory;
}

/// The schema's components of `r`, in schema order.
template <class Fields, class Record>
std::vector<double> flattened(const Fields& fields, const Record& r, std::set<std::string>& names) {
  std::vector<double> out;
  mobarm::robot::for_each_plant_field(fields, [&](const auto& f) {
    CHECK(names.insert(std::string(f.name)).second);
    CHECK_FALSE(f.signal.empty());
    const auto values = f.get(r);
    std::size_t labelled = 0;
    for (auto l : f.labels) labelled += l.empty() ? 0 : 1;
    CHECK(labelled == values.size());  // one label per component
    out.insert(out.end(), values.begin(), values.end());
  });
  return out;
}

}  // namespace

TEST_CASE("plant schemas read every component once, in memory order", "[robot][schema]") {
  static_assert(sizeof(PlantInputs<double>) % sizeof(double) == 0 &&
                sizeof(PlantOutputs<double>) % sizeof(double) == 0);
  std::set<std::string> names;
  PlantInputs<double> in;
  const auto in_memory = numbered(in);
  CHECK(flattened(mobarm::robot::plant_input_fields<double>(), in, names) == in_memory);
  PlantOutputs<double> out;
  const auto out_memory = numbered(out);
  CHECK(flattened(mobarm::robot::plant_output_fields<double>(), out, names) == out_memory);
}

TEST_CASE("the batched plant's per-robot records are RobotPlant's", "[robot][schema][batched]") {
  constexpr int N = 3;
  auto batch = std::make_unique<mobarm::robot::BatchedRobotPlant<double, N>>();
  std::array<mobarm::robot::RobotPlantParameters, N> params{};
  REQUIRE_FALSE(batch->configure(params));
  typename mobarm::robot::BatchedRobotPlant<double, N>::Inputs u;
  for (int i = 0; i < N; ++i) {
    u.voltage_right[i] = 1.0 + i;
    u.voltage_left[i] = -0.5 * i;
    for (int j = 0; j < 4; ++j) u.servo_command[j][i] = 100.0 * (j + 1) + i;
  }
  for (int k = 0; k < 50; ++k) batch->step(u);
  for (int i = 0; i < N; ++i) {
    const auto m = batch->measurement(i);
    const auto& o = batch->outputs();
    CHECK(m.wheel_speed_right == o.wheel_speed_right[i]);
    CHECK(m.wheel_angle[1] == o.wheel_angle[1][i]);
    CHECK(m.joint_angle[3] == o.joint_angle[3][i]);
    CHECK(m.pose.heading == o.heading[i]);
    CHECK(m.twist.omega == o.omega[i]);
    const auto a = batch->applied_input(i);
    CHECK(a.voltage_right == u.voltage_right[i]);
    CHECK(a.servo_command[2] == u.servo_command[2][i]);
  }
}
