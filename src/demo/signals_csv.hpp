#pragma once
// CSV of recorded Signals: one row per record, SI units, column names with units.
#include <cstdio>
#include <span>
#include <string>

#include "mobarm/robot/mobile_manipulator.hpp"

namespace mobarm::apps {

inline constexpr const char* kSignalsCsvHeader =
    "time_s,x_m,y_m,theta_rad,heading_rad,v_m_s,omega_rad_s,"
    "wheel_ref_right_rad_s,wheel_ref_left_rad_s,wheel_speed_right_rad_s,wheel_speed_left_rad_s,"
    "voltage_right_v,voltage_left_v,"
    "ref_theta1_rad,ref_theta2_rad,ref_theta3_rad,ref_gripper_rad,"
    "theta1_rad,theta2_rad,theta3_rad,gripper_rad,"
    "elbow_ref_rad,elbow_rad,tool_x_m,tool_y_m,tool_z_m,tool_world_x_m,tool_world_y_m,tool_world_z_m,"
    "mode,waypoint,target,faults";

template <typename Scalar>
bool write_signals_csv(const std::string& path, std::span<const robot::Signals<Scalar>> records) {
  std::FILE* f = std::fopen(path.c_str(), "w");
  if (!f) return false;
  std::fprintf(f, "%s\n", kSignalsCsvHeader);
  for (const auto& r : records) {
    std::fprintf(f, "%.6f,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g", r.time_s, double(r.x), double(r.y), double(r.theta),
                 double(r.heading), double(r.v), double(r.omega));
    for (auto v : r.wheel_reference) std::fprintf(f, ",%.9g", double(v));
    for (auto v : r.wheel_speed) std::fprintf(f, ",%.9g", double(v));
    for (auto v : r.wheel_voltage) std::fprintf(f, ",%.9g", double(v));
    for (auto v : r.joint_reference) std::fprintf(f, ",%.12g", double(v));
    for (auto v : r.joint_angle) std::fprintf(f, ",%.12g", double(v));
    std::fprintf(f, ",%.12g,%.12g", double(r.elbow_reference), double(r.elbow));
    for (auto v : r.tool_arm) std::fprintf(f, ",%.9g", double(v));
    for (auto v : r.tool_world) std::fprintf(f, ",%.9g", double(v));
    std::fprintf(f, ",%d,%d,%d,%u\n", static_cast<int>(r.mode), r.waypoint_index, r.target_index, r.faults);
  }
  return std::fclose(f) == 0;
}

}  // namespace mobarm::apps
