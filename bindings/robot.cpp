// Scenarios (as flat dicts of dotted keys), the composed robot, the plant-only robot and run results
// as numpy arrays that view C++-owned columns without copying.
#include <chrono>
#include <cmath>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "common.hpp"
#include "mobarm/robot/mobile_manipulator.hpp"
#include "mobarm/robot/recorder.hpp"
#include "mobarm/robot/robot_plant.hpp"
#include "mobarm/host/run_summary.hpp"
#include "mobarm/robot/scenario.hpp"

namespace mobarm::bindings {
namespace {

using robot::Scenario;
using Manipulator = robot::MobileManipulator<double>;
using Record = robot::Signals<double>;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// ---------------------------------------------------------------------------------------------
// The scenario's fields, once: key, unit, what it is and where its default comes from, and how to
// reach it.  Both directions (to_dict, from_dict) and `mobarm params` read this table.
enum class Kind { kReal, kBool, kEnum, kTriple, kGain };

struct Field {
  const char* key;
  const char* unit;
  const char* doc;
  Kind kind;
  void* (*at)(Scenario&);
  std::vector<const char*> choices{};  // kEnum: names in enum order
  int gain_member = 0;                 // kGain: 0 kc, 1 ti_s
  bool servo_gain = false;             // kGain: servo (true) or wheel (false)
};

#define MOBARM_AT(expr) [](Scenario& s) -> void* { return &(expr); }

const std::vector<Field>& fields() {
  static const std::vector<Field> table = {
      {"duration_s", "s", "simulated time", Kind::kReal, MOBARM_AT(s.duration_s)},
      {"initial_heading_rad", "rad", "heading at the first waypoint (MODEL.md s8: 0, assumed)", Kind::kReal,
       MOBARM_AT(s.initial_heading_rad)},
      {"dt", "s", "fixed step (Table 1)", Kind::kReal, MOBARM_AT(s.robot.plant.dt)},
      {"discretization", "", "plants discretized by zoh (exact, default) or tustin", Kind::kEnum,
       MOBARM_AT(s.robot.plant.discretization), {"zoh", "tustin"}},
      {"voltage_limit_v", "V", "|u| limit of the wheel voltages; inf = none (Q3)", Kind::kReal,
       MOBARM_AT(s.robot.voltage_limit_v)},
      {"wheel_reference_margin", "1", "wheel references <= margin K_s u_max (Q1)", Kind::kReal,
       MOBARM_AT(s.robot.wheel_reference_margin)},
      {"servo_reading", "", "Q2 reading: outer_loop (b) or unit_gain (a)", Kind::kEnum,
       MOBARM_AT(s.robot.servo_reading), {"outer_loop", "unit_gain"}},
      {"servo_closed_loop_time_constant_s", "s", "SIMC tau_c; None = the servo dead time (Q2)", Kind::kReal,
       MOBARM_AT(s.robot.servo_closed_loop_time_constant_s)},
      {"wheel_gains.kc", "V/(rad/s)", "wheel PI gain; None = modulus optimum (Q4)", Kind::kGain,
       MOBARM_AT(s.robot.wheel_gains), {}, 0, false},
      {"wheel_gains.ti_s", "s", "wheel PI integral time; None = modulus optimum (Q4)", Kind::kGain,
       MOBARM_AT(s.robot.wheel_gains), {}, 1, false},
      {"servo_gains.kc", "1/rad", "joint PI gain; None = SIMC (Q2)", Kind::kGain, MOBARM_AT(s.robot.servo_gains), {}, 0,
       true},
      {"servo_gains.ti_s", "s", "joint PI integral time; None = SIMC (Q2)", Kind::kGain,
       MOBARM_AT(s.robot.servo_gains), {}, 1, true},
      {"gripper_home_rad", "rad", "gripper setpoint where a target sets none", Kind::kReal,
       MOBARM_AT(s.robot.gripper_home_rad)},
      {"mount_m", "m", "arm-frame origin in the chassis frame (Q9)", Kind::kTriple, MOBARM_AT(s.robot.mount_m)},
      {"drive.half_track_m", "m", "L, half the track (Table 2 '2b = 0.48 m', T3)", Kind::kReal,
       MOBARM_AT(s.robot.plant.drive.half_track_m)},
      {"drive.wheel_radius_right_m", "m", "R_R (Table 2)", Kind::kReal,
       MOBARM_AT(s.robot.plant.drive.wheel_radius_right_m)},
      {"drive.wheel_radius_left_m", "m", "R_L (Table 2)", Kind::kReal, MOBARM_AT(s.robot.plant.drive.wheel_radius_left_m)},
      {"wheel.b0", "rad/(V s^3)", "wheel plant numerator (eq. 6)", Kind::kReal, MOBARM_AT(s.robot.plant.wheel.b0)},
      {"wheel.a1", "1/s", "wheel plant s^1 coefficient (eq. 6)", Kind::kReal, MOBARM_AT(s.robot.plant.wheel.a1)},
      {"wheel.a0", "1/s^2", "wheel plant s^0 coefficient (eq. 6)", Kind::kReal, MOBARM_AT(s.robot.plant.wheel.a0)},
      {"servo.gain", "rad/unit", "servo K (eq. 16)", Kind::kReal, MOBARM_AT(s.robot.plant.servo.gain)},
      {"servo.time_constant_s", "s", "servo tau (eq. 16)", Kind::kReal, MOBARM_AT(s.robot.plant.servo.time_constant_s)},
      {"servo.delay_s", "s", "servo lambda (eq. 16, sign corrected T15)", Kind::kReal,
       MOBARM_AT(s.robot.plant.servo.delay_s)},
      {"arm.l0", "m", "arm origin to joint-1 axis (Table 2)", Kind::kReal, MOBARM_AT(s.robot.arm.l0)},
      {"arm.l1", "m", "joint-1 axis to shoulder (Table 2)", Kind::kReal, MOBARM_AT(s.robot.arm.l1)},
      {"arm.l2", "m", "link 2 (Table 2)", Kind::kReal, MOBARM_AT(s.robot.arm.l2)},
      {"arm.l3", "m", "link 3 (Table 2)", Kind::kReal, MOBARM_AT(s.robot.arm.l3)},
      {"arm.l3_inner", "m", "crank l3I (Table 2)", Kind::kReal, MOBARM_AT(s.robot.arm.l3_inner)},
      {"arm.l3_outer", "m", "rear lever l3O (Table 2)", Kind::kReal, MOBARM_AT(s.robot.arm.l3_outer)},
      {"arm.l4", "m", "rod l4 (Table 2)", Kind::kReal, MOBARM_AT(s.robot.arm.l4)},
      {"arm.d5", "m", "lateral tool offset (Table 2)", Kind::kReal, MOBARM_AT(s.robot.arm.d5)},
      {"arm.h1", "m", "shoulder height (MODEL.md s8 default 0, T11)", Kind::kReal, MOBARM_AT(s.robot.arm.h1)},
      {"arm.l5", "m", "wrist to tool (MODEL.md s8 default 0, T11)", Kind::kReal, MOBARM_AT(s.robot.arm.l5)},
      {"arm.servo_min", "rad", "servo lower limits theta1..3 (assumed 0)", Kind::kTriple, MOBARM_AT(s.robot.arm.servo_min)},
      {"arm.servo_max", "rad", "servo upper limits theta1..3 (assumed pi)", Kind::kTriple, MOBARM_AT(s.robot.arm.servo_max)},
      {"arm.home", "rad", "home (theta1, theta2, theta3_0) (Q6: 90 deg each)", Kind::kTriple, MOBARM_AT(s.robot.arm.home)},
      {"base.law", "", "move_to_point (Corke) or polar_pose (Astolfi) (Q1)", Kind::kEnum, MOBARM_AT(s.robot.base.law),
       {"move_to_point", "polar_pose"}},
      {"base.k_rho", "1/s", "move-to-point distance gain (Q1)", Kind::kReal, MOBARM_AT(s.robot.base.k_rho)},
      {"base.k_alpha", "1/s", "move-to-point heading gain (Q1)", Kind::kReal, MOBARM_AT(s.robot.base.k_alpha)},
      {"base.polar_k_rho", "1/s", "polar law k_rho (Q1)", Kind::kReal, MOBARM_AT(s.robot.base.polar_k_rho)},
      {"base.polar_k_alpha", "1/s", "polar law k_alpha (Q1)", Kind::kReal, MOBARM_AT(s.robot.base.polar_k_alpha)},
      {"base.polar_k_beta", "1/s", "polar law k_beta (Q1)", Kind::kReal, MOBARM_AT(s.robot.base.polar_k_beta)},
      {"base.final_heading_rad", "rad", "polar law goal heading; None = last segment", Kind::kReal,
       MOBARM_AT(s.robot.base.final_heading_rad)},
      {"base.v_max", "m/s", "speed limit (Q1 0.2; paper preset 0.4 for 95 s, s13)", Kind::kReal,
       MOBARM_AT(s.robot.base.v_max)},
      {"base.omega_max", "rad/s", "yaw-rate limit (Q1)", Kind::kReal, MOBARM_AT(s.robot.base.omega_max)},
      {"base.accept_radius_m", "m", "intermediate waypoint accept radius (Q1)", Kind::kReal,
       MOBARM_AT(s.robot.base.accept_radius_m)},
      {"base.final_accept_radius_m", "m", "final waypoint accept radius (Q1)", Kind::kReal,
       MOBARM_AT(s.robot.base.final_accept_radius_m)},
      {"supervisor.wheel_still_rad_s", "rad/s", "epsilon_w of the switch (s7)", Kind::kReal,
       MOBARM_AT(s.robot.supervisor.wheel_still_rad_s)},
      {"supervisor.joint_tolerance_rad", "rad", "target reached within (Q6: 0.5 deg)", Kind::kReal,
       MOBARM_AT(s.robot.supervisor.joint_tolerance_rad)},
      {"supervisor.settle_time_s", "s", "held for (Q6: 0.1 s)", Kind::kReal, MOBARM_AT(s.robot.supervisor.settle_time_s)},
      {"supervisor.advance", "", "settled (Q6) or fixed_dwell", Kind::kEnum, MOBARM_AT(s.robot.supervisor.advance),
       {"settled", "fixed_dwell"}},
      {"supervisor.dwell_s", "s", "fixed-dwell time (Q6 alternative: 1 s)", Kind::kReal,
       MOBARM_AT(s.robot.supervisor.dwell_s)},
      {"supervisor.robust", "", "re-engage the base after a push at rest (s13)", Kind::kBool,
       MOBARM_AT(s.robot.supervisor.robust)},
  };
  return table;
}
#undef MOBARM_AT

/// NaN marks "derived" for these reals; Python sees None.
bool none_means_nan(const std::string& key) {
  return key == "servo_closed_loop_time_constant_s" || key == "base.final_heading_rad";
}

std::string shown(const py::handle& value) { return py::repr(value).cast<std::string>(); }

[[noreturn]] void reject(const std::string& key, const py::handle& value, const std::string& expected) {
  throw py::value_error("scenario key '" + key + "' = " + shown(value) + ": expected " + expected);
}

double as_real(const std::string& key, const py::handle& value) {
  if (py::isinstance<py::bool_>(value) || !(py::isinstance<py::float_>(value) || py::isinstance<py::int_>(value)))
    reject(key, value, "a number");
  return value.cast<double>();
}

py::list rows(const double* data, std::size_t n, std::size_t k) {
  py::list out;
  for (std::size_t i = 0; i < n; ++i) {
    py::list row;
    for (std::size_t j = 0; j < k; ++j) row.append(data[i * k + j]);
    out.append(row);
  }
  return out;
}

py::dict to_dict(Scenario s) {
  py::dict d;
  d["name"] = std::string(s.name);
  for (const Field& f : fields()) {
    void* p = f.at(s);
    switch (f.kind) {
      case Kind::kReal: {
        const double v = *static_cast<double*>(p);
        d[f.key] = (std::isnan(v) && none_means_nan(f.key)) ? py::object(py::none()) : py::object(py::float_(v));
        break;
      }
      case Kind::kBool: d[f.key] = *static_cast<bool*>(p); break;
      case Kind::kEnum: d[f.key] = f.choices[*static_cast<std::uint8_t*>(p)]; break;
      case Kind::kTriple: {
        const auto& a = *static_cast<std::array<double, 3>*>(p);
        d[f.key] = py::make_tuple(a[0], a[1], a[2]);
        break;
      }
      case Kind::kGain: {
        const auto& g = *static_cast<std::optional<control::PiGains>*>(p);
        d[f.key] = g ? py::object(py::float_(f.gain_member == 0 ? g->kc : g->ti_s)) : py::object(py::none());
        break;
      }
    }
  }
  std::vector<double> flat;
  for (const auto& w : s.waypoints) flat.insert(flat.end(), {w.x, w.y});
  d["waypoints"] = rows(flat.data(), s.waypoints.size(), 2);
  flat.clear();
  for (const auto& t : s.arm_targets) flat.insert(flat.end(), {t.x, t.y, t.z, t.gripper_rad});
  py::list targets = rows(flat.data(), s.arm_targets.size(), 4);
  for (auto row : targets) {
    py::list r = row.cast<py::list>();
    if (std::isnan(r[3].cast<double>())) r[3] = py::none();
  }
  d["arm_targets"] = targets;
  flat.clear();
  for (const auto& p : s.pushes) flat.insert(flat.end(), {p.time_s, p.dx_m, p.dy_m});
  d["pushes"] = rows(flat.data(), s.pushes.size(), 3);
  return d;
}

/// A list of rows of `k` numbers (the last optional when `optional_last`).
std::vector<std::vector<double>> as_rows(const std::string& key, const py::handle& value, std::size_t k,
                                         bool optional_last = false) {
  if (!py::isinstance<py::sequence>(value) || py::isinstance<py::str>(value)) reject(key, value, "a list of rows");
  std::vector<std::vector<double>> out;
  std::size_t i = 0;
  for (const auto& row : value.cast<py::sequence>()) {
    const std::string at = key + "[" + std::to_string(i++) + "]";
    if (!py::isinstance<py::sequence>(row) || py::isinstance<py::str>(row)) reject(at, row, "a row of numbers");
    const auto seq = row.cast<py::sequence>();
    const std::size_t n = seq.size();
    if (!(n == k || (optional_last && n == k - 1)))
      reject(at, row, std::to_string(optional_last ? k - 1 : k) + (optional_last ? " or " + std::to_string(k) : "") +
                          " numbers");
    std::vector<double> r;
    for (std::size_t j = 0; j < n; ++j)
      r.push_back(optional_last && j == k - 1 && seq[j].is_none() ? kNaN : as_real(at, seq[j]));
    if (r.size() < k) r.push_back(kNaN);
    out.push_back(std::move(r));
  }
  return out;
}

Scenario from_dict(const py::dict& d) {
  Scenario s;
  s.name = "custom";
  if (d.contains("name")) {
    const std::string name = py::str(d["name"]);
    if (auto preset = robot::scenario_by_name(name)) s.name = preset->name;
  }
  for (const auto& [k, value] : d) {
    const std::string key = py::str(k);
    if (key == "name") continue;
    if (key == "waypoints") {
      s.waypoints.clear();
      for (const auto& r : as_rows(key, value, 2)) s.waypoints.push_back({r[0], r[1]});
      continue;
    }
    if (key == "arm_targets") {
      s.arm_targets.clear();
      for (const auto& r : as_rows(key, value, 4, true)) s.arm_targets.push_back({r[0], r[1], r[2], r[3]});
      continue;
    }
    if (key == "pushes") {
      s.pushes.clear();
      for (const auto& r : as_rows(key, value, 3)) s.pushes.push_back({r[0], r[1], r[2]});
      continue;
    }
    const Field* field = nullptr;
    for (const Field& f : fields())
      if (key == f.key) field = &f;
    if (!field) throw py::value_error("unknown scenario key '" + key + "' (mobarm params lists the keys)");
    void* p = field->at(s);
    switch (field->kind) {
      case Kind::kReal:
        *static_cast<double*>(p) = (value.is_none() && none_means_nan(key)) ? kNaN : as_real(key, value);
        break;
      case Kind::kBool:
        if (!py::isinstance<py::bool_>(value)) reject(key, value, "true or false");
        *static_cast<bool*>(p) = value.cast<bool>();
        break;
      case Kind::kEnum: {
        const std::string name = py::isinstance<py::str>(value) ? value.cast<std::string>() : "";
        std::size_t i = 0;
        while (i < field->choices.size() && name != field->choices[i]) ++i;
        if (i == field->choices.size()) {
          std::string expected = "one of";
          for (const char* c : field->choices) expected += std::string(" '") + c + "'";
          reject(key, value, expected);
        }
        *static_cast<std::uint8_t*>(p) = static_cast<std::uint8_t>(i);
        break;
      }
      case Kind::kTriple: {
        const auto r = as_rows(key, py::make_tuple(value), 3);
        *static_cast<std::array<double, 3>*>(p) = {r[0][0], r[0][1], r[0][2]};
        break;
      }
      case Kind::kGain: {
        auto& g = *static_cast<std::optional<control::PiGains>*>(p);
        // None means "derived": it sets nothing, so that the other member of the pair can still be
        // given (the full dict of a preset carries None for both).
        if (value.is_none()) break;
        if (!g) {
          auto derived = field->servo_gain ? s.robot.servo_pi_gains() : s.robot.wheel_pi_gains();
          g = derived ? derived.value() : control::PiGains{};
        }
        (field->gain_member == 0 ? g->kc : g->ti_s) = as_real(key, value);
        break;
      }
    }
  }
  return s;
}

// ---------------------------------------------------------------------------------------------
// Run results: one contiguous column per signal, (N,) or (N, k) float64 row-major.
struct Columns {
  std::size_t rows = 0;
  std::vector<double> time, pose, twist, wheel_reference, wheel_speed, wheel_voltage, joint_reference, joint_angle,
      servo_command, elbow, tool_arm, tool_world;
  std::vector<std::uint8_t> mode, waypoint, target;
  std::vector<std::uint32_t> faults;

  void reserve(std::size_t n) {
    for (auto* v : {&time}) v->reserve(n);
    pose.reserve(4 * n);
    for (auto* v : {&twist, &wheel_reference, &wheel_speed, &wheel_voltage, &elbow}) v->reserve(2 * n);
    for (auto* v : {&joint_reference, &joint_angle, &servo_command}) v->reserve(4 * n);
    for (auto* v : {&tool_arm, &tool_world}) v->reserve(3 * n);
    for (auto* v : {&mode, &waypoint, &target}) v->reserve(n);
    faults.reserve(n);
  }
  void append(const Record& r) {
    ++rows;
    time.push_back(r.time_s);
    pose.insert(pose.end(), {r.x, r.y, r.theta, r.heading});
    twist.insert(twist.end(), {r.v, r.omega});
    wheel_reference.insert(wheel_reference.end(), r.wheel_reference.begin(), r.wheel_reference.end());
    wheel_speed.insert(wheel_speed.end(), r.wheel_speed.begin(), r.wheel_speed.end());
    wheel_voltage.insert(wheel_voltage.end(), r.wheel_voltage.begin(), r.wheel_voltage.end());
    joint_reference.insert(joint_reference.end(), r.joint_reference.begin(), r.joint_reference.end());
    joint_angle.insert(joint_angle.end(), r.joint_angle.begin(), r.joint_angle.end());
    servo_command.insert(servo_command.end(), r.servo_command.begin(), r.servo_command.end());
    elbow.insert(elbow.end(), {r.elbow_reference, r.elbow});
    tool_arm.insert(tool_arm.end(), r.tool_arm.begin(), r.tool_arm.end());
    tool_world.insert(tool_world.end(), r.tool_world.begin(), r.tool_world.end());
    mode.push_back(static_cast<std::uint8_t>(r.mode));
    waypoint.push_back(r.waypoint_index);
    target.push_back(r.target_index);
    faults.push_back(r.faults);
  }
};

/// The robot together with the scenario it was built from (the summary reads the targets).
struct PyRobot {
  Scenario scenario;
  Manipulator robot;
};

struct RunResult {
  Scenario scenario;
  Columns columns;
  std::unique_ptr<host::RunSummary> summary;
};

template <class T>
py::array view(const py::object& owner, const std::vector<T>& v, std::size_t rows, std::size_t k) {
  std::vector<py::ssize_t> shape{static_cast<py::ssize_t>(rows)};
  std::vector<py::ssize_t> strides{static_cast<py::ssize_t>(k * sizeof(T))};
  if (k > 1) {
    shape.push_back(static_cast<py::ssize_t>(k));
    strides.push_back(sizeof(T));
  }
  py::array a(py::dtype::of<T>(), shape, strides, v.data(), owner);
  // Views into the result are read-only: the C++ object owns the data.
  py::detail::array_proxy(a.ptr())->flags &= ~py::detail::npy_api::NPY_ARRAY_WRITEABLE_;
  return a;
}

py::dict summary_dict(const host::RunSummary& r) {
  py::dict d;
  d["duration_s"] = r.duration_s;
  d["braking_time_s"] = r.braking_time_s;
  d["switch_time_s"] = r.switch_time_s;
  d["done_time_s"] = r.done_time_s;
  d["waypoint_time_s"] = std::vector<double>(r.waypoint_time_s.begin(), r.waypoint_time_s.begin() + r.waypoint_count);
  d["target_error_m"] = std::vector<double>(r.target_error_m.begin(), r.target_error_m.begin() + r.target_count);
  d["target_reached_s"] = std::vector<double>(r.target_reached_s.begin(), r.target_reached_s.begin() + r.target_count);
  d["peak_voltage_v"] = std::vector<double>(r.peak_voltage_v.begin(), r.peak_voltage_v.end());
  d["final_position_m"] = py::make_tuple(r.final_x, r.final_y);
  d["final_distance_to_goal_m"] = r.final_distance_to_goal_m;
  d["final_mode"] = control::mode_name(r.final_mode);
  d["faults"] = r.faults;
  d["recovering_ticks"] = r.recovering_ticks;
  return d;
}

}  // namespace

robot::Scenario scenario_arg(const py::object& scenario) {
  if (py::isinstance<py::str>(scenario)) {
    const auto name = scenario.cast<std::string>();
    auto preset = robot::scenario_by_name(name);
    if (!preset) throw py::value_error("scenario = '" + name + "': expected 'paper', 'battery' or a dict");
    return *preset;
  }
  if (!py::isinstance<py::dict>(scenario)) throw py::value_error("scenario: expected a preset name or a dict");
  return from_dict(scenario.cast<py::dict>());
}


void bind_robot(py::module_& m) {
  m.def("scenario_dict", [](const std::string& name) { return to_dict(scenario_arg(py::str(name))); },
        py::arg("name"), "The preset `name` ('paper', 'battery') as a flat dict of dotted keys (SI units).");
  m.def("scenario_names", [] { return std::vector<std::string>(robot::kScenarioNames.begin(), robot::kScenarioNames.end()); });
  m.def(
      "scenario_fields",
      [] {
        py::list out;
        for (const Field& f : fields()) out.append(py::make_tuple(f.key, f.unit, f.doc));
        out.append(py::make_tuple("waypoints", "m", "rows (x, y) in the world; the first is the start (Table 3)"));
        out.append(py::make_tuple("arm_targets", "m, rad", "rows (x, y, z[, gripper]) in the arm frame (Table 3)"));
        out.append(py::make_tuple("pushes", "s, m", "rows (time, dx, dy): pose jumps in the world (Q7)"));
        return out;
      },
      "Every scenario key as (key, unit, description and source).");
  m.def(
      "validate_scenario",
      [](const py::object& scenario) {
        const Scenario s = scenario_arg(scenario);
        (void)unwrap(Manipulator::create(s));
        return to_dict(s);
      },
      py::arg("scenario"),
      "Builds the robot once to check every parameter and target; returns the scenario as a dict.\n"
      "Raises ParameterError / UnreachableError naming the parameter and the value.");

  py::class_<Record>(m, "Signals", "One tick of the closed loop (SI units; wheel pairs are (right, left)).")
      .def_readonly("time_s", &Record::time_s)
      .def_readonly("x", &Record::x)
      .def_readonly("y", &Record::y)
      .def_readonly("theta", &Record::theta, "heading wrapped to (-pi, pi] [rad]")
      .def_readonly("heading", &Record::heading, "continuous heading [rad]")
      .def_readonly("v", &Record::v)
      .def_readonly("omega", &Record::omega)
      .def_readonly("wheel_reference", &Record::wheel_reference)
      .def_readonly("wheel_speed", &Record::wheel_speed)
      .def_readonly("wheel_voltage", &Record::wheel_voltage)
      .def_readonly("joint_reference", &Record::joint_reference)
      .def_readonly("joint_angle", &Record::joint_angle)
      .def_readonly("servo_command", &Record::servo_command)
      .def_readonly("elbow_reference", &Record::elbow_reference)
      .def_readonly("elbow", &Record::elbow)
      .def_readonly("tool_arm", &Record::tool_arm)
      .def_readonly("tool_world", &Record::tool_world)
      .def_property_readonly("mode", [](const Record& r) { return control::mode_name(r.mode); })
      .def_readonly("waypoint_index", &Record::waypoint_index)
      .def_readonly("target_index", &Record::target_index)
      .def_readonly("faults", &Record::faults);

  py::class_<RunResult>(m, "RunResult",
                        "Signals of a run as read-only numpy views on C++-owned columns (no copy), one row per\n"
                        "recorded tick; plus the run summary.")
      .def_property_readonly("rows", [](const RunResult& r) { return r.columns.rows; })
#define MOBARM_COLUMN(name, k, doc)                                                                              \
  .def_property_readonly(                                                                                        \
      #name, [](const py::object& self) { const auto& c = self.cast<const RunResult&>().columns;                   \
                                          return view(self, c.name, c.rows, k); }, doc)
      MOBARM_COLUMN(time, 1, "(N,) [s]")
      MOBARM_COLUMN(pose, 4, "(N, 4): x [m], y [m], theta wrapped [rad], heading continuous [rad]")
      MOBARM_COLUMN(twist, 2, "(N, 2): v [m/s], omega [rad/s], mean over the previous step")
      MOBARM_COLUMN(wheel_reference, 2, "(N, 2): right, left [rad/s]")
      MOBARM_COLUMN(wheel_speed, 2, "(N, 2): right, left [rad/s]")
      MOBARM_COLUMN(wheel_voltage, 2, "(N, 2): right, left [V]")
      MOBARM_COLUMN(joint_reference, 4, "(N, 4): theta1, theta2, theta3 (servo), gripper [rad]")
      MOBARM_COLUMN(joint_angle, 4, "(N, 4): theta1, theta2, theta3 (servo), gripper [rad]")
      MOBARM_COLUMN(servo_command, 4, "(N, 4): servo plant inputs")
      MOBARM_COLUMN(elbow, 2, "(N, 2): theta3_0 reference, measured (12F) [rad]")
      MOBARM_COLUMN(tool_arm, 3, "(N, 3): tool point in the arm frame [m]")
      MOBARM_COLUMN(tool_world, 3, "(N, 3): tool point in the world [m]")
      MOBARM_COLUMN(mode, 1, "(N,) uint8: 0 driving, 1 braking, 2 arm, 3 recovering, 4 done")
      MOBARM_COLUMN(waypoint, 1, "(N,) uint8: waypoint being steered to")
      MOBARM_COLUMN(target, 1, "(N,) uint8: arm target in progress")
      MOBARM_COLUMN(faults, 1, "(N,) uint32: fault bits raised so far")
#undef MOBARM_COLUMN
      .def_property_readonly("summary", [](const RunResult& r) { return summary_dict(*r.summary); })
      .def_property_readonly("scenario", [](const RunResult& r) { return to_dict(r.scenario); });

  py::class_<PyRobot>(m, "MobileManipulator",
                      "The composed closed loop at a fixed dt: waypoint base, wheel PI, servo joints, supervisor.")
      .def(py::init([](const py::object& scenario) {
             Scenario s = scenario_arg(scenario);
             auto robot = unwrap(Manipulator::create(s));
             return PyRobot{s, std::move(robot)};
           }),
           py::arg("scenario") = "paper", "From a preset name or a scenario dict (mobarm.load_scenario).")
      .def("step", [](PyRobot& r) { r.robot.step(); },
           "One tick. Read the tick's record from `last` (a view, valid until the next step); step()\n"
           "itself returns nothing so that a Python loop pays only for the call.")
      .def("reset", [](PyRobot& r) { r.robot.reset(); }, "Back to t = 0.")
      .def(
          "run",
          [](PyRobot& self, std::optional<double> duration_s, std::size_t decimation) {
            auto result = std::make_unique<RunResult>();
            result->scenario = self.scenario;
            result->summary = std::make_unique<host::RunSummary>(result->scenario);
            const double duration = duration_s.value_or(self.scenario.duration_s);
            if (!(duration > 0.0)) throw ParameterError(Error{ErrorCode::kNotPositive, "duration_s", duration});
            if (decimation == 0) throw ParameterError(Error{ErrorCode::kNotPositive, "decimation", 0.0});
            const auto ticks = static_cast<std::size_t>(std::llround(duration / self.robot.dt()));
            result->columns.reserve(robot::Recorder<Record>::capacity_for(ticks, decimation));
            {
              py::gil_scoped_release release;
              std::size_t k = 0;
              auto& columns = result->columns;
              auto& summary = *result->summary;
              self.robot.run(duration, [&](const Record& r) noexcept {
                summary(r);
                if (k++ % decimation == 0) columns.append(r);  // reserved: never reallocates
              });
            }
            return result;
          },
          py::arg("duration_s") = py::none(), py::arg("decimation") = 1,
          "Runs in C++ with the GIL released, from the current state, for duration_s [s] (default: the\n"
          "scenario's); records every `decimation`-th tick.")
      .def_property_readonly("time_s", [](const PyRobot& r) { return r.robot.time_s(); })
      .def_property_readonly("tick", [](const PyRobot& r) { return r.robot.tick(); })
      .def_property_readonly("dt", [](const PyRobot& r) { return r.robot.dt(); })
      .def_property_readonly("scenario", [](const PyRobot& r) { return to_dict(r.scenario); })
      .def_property_readonly("last", [](const PyRobot& r) -> const Record& { return r.robot.last(); },
                             py::return_value_policy::reference_internal);

  using Plant = robot::RobotPlant<double>;
  py::class_<Plant>(m, "RobotPlant",
                    "The robot without controllers: wheel voltages [V] and servo commands in; wheel speeds\n"
                    "[rad/s], servo angles [rad] and pose out. Close the loop with your own controller.")
      .def(py::init([](const py::object& scenario) { return unwrap(Plant::create(scenario_arg(scenario).robot.plant)); }),
           py::arg("scenario") = "paper")
      .def(
          "step",
          [](Plant& plant, const Eigen::Vector2d& voltages, const Eigen::Vector4d& servo_commands) {
            robot::PlantInputs<double> in;
            in.voltage_right = voltages(0);
            in.voltage_left = voltages(1);
            for (int j = 0; j < robot::kServos; ++j) in.servo_command[j] = servo_commands(j);
            return plant.step(in);
          },
          py::arg("voltages"), py::arg("servo_commands"),
          "One step with voltages (right, left) [V] and four servo commands; returns the fault bits raised\n"
          "(1: non-finite input, held the last valid one).")
      .def(
          "reset",
          [](Plant& plant, const Eigen::Vector3d& pose, const Eigen::Vector4d& joint_angles) {
            plant.reset(kinematics::Pose<double>::at(pose(0), pose(1), pose(2)),
                        {joint_angles(0), joint_angles(1), joint_angles(2), joint_angles(3)});
          },
          py::arg("pose"), py::arg("joint_angles"), "At rest at pose (x, y, heading), servos holding joint_angles [rad].")
      .def(
          "simulate",
          [](Plant& plant, const py::object& voltages, const py::object& servo_commands) {
            const auto u = rows_of(voltages, "voltages (N, 2)", 2);
            const auto c = rows_of(servo_commands, "servo_commands (N, 4)", 4);
            const py::ssize_t n = u.shape(0);
            if (c.shape(0) != n)
              throw ParameterError(Error{ErrorCode::kWrongSize, "servo_commands rows", double(c.shape(0)), double(n)});
            py::array_t<double> speeds({n, py::ssize_t(2)}), angles({n, py::ssize_t(4)}), pose({n, py::ssize_t(4)});
            py::array_t<std::uint32_t> faults(n);
            const double* pu = u.data();
            const double* pc = c.data();
            double *ps = speeds.mutable_data(), *pa = angles.mutable_data(), *pp = pose.mutable_data();
            std::uint32_t* pf = faults.mutable_data();
            {
              py::gil_scoped_release release;
              robot::PlantInputs<double> in;
              for (py::ssize_t k = 0; k < n; ++k) {
                in.voltage_right = pu[2 * k];
                in.voltage_left = pu[2 * k + 1];
                for (int j = 0; j < robot::kServos; ++j) in.servo_command[j] = pc[4 * k + j];
                pf[k] = plant.step(in);
                const auto& o = plant.outputs();
                ps[2 * k] = o.wheel_speed_right;
                ps[2 * k + 1] = o.wheel_speed_left;
                for (int j = 0; j < robot::kServos; ++j) pa[4 * k + j] = o.joint_angle[j];
                pp[4 * k] = o.pose.x;
                pp[4 * k + 1] = o.pose.y;
                pp[4 * k + 2] = o.pose.theta;
                pp[4 * k + 3] = o.pose.heading;
              }
            }
            py::dict out;
            out["wheel_speeds"] = speeds;
            out["joint_angles"] = angles;
            out["pose"] = pose;
            out["faults"] = faults;
            return out;
          },
          py::arg("voltages"), py::arg("servo_commands"),
          "Open-loop run (python-control's forced_response for the robot): row k of voltages (N, 2) [V]\n"
          "and servo_commands (N, 4) is applied at step k; returns the outputs after each step as\n"
          "wheel_speeds (N, 2), joint_angles (N, 4), pose (N, 4: x, y, theta, heading) and faults (N,).\n"
          "Runs in C++ with the GIL released.")
      .def_property_readonly("wheel_speeds",
                             [](const Plant& p) {
                               return Eigen::Vector2d(p.outputs().wheel_speed_right, p.outputs().wheel_speed_left);
                             })
      .def_property_readonly("joint_angles",
                             [](const Plant& p) {
                               const auto& a = p.outputs().joint_angle;
                               return Eigen::Vector4d(a[0], a[1], a[2], a[3]);
                             })
      .def_property_readonly("pose",
                             [](const Plant& p) {
                               const auto& q = p.outputs().pose;
                               return Eigen::Vector4d(q.x, q.y, q.theta, q.heading);
                             })
      .def("servo_command_for", &Plant::servo_command_for, py::arg("joint"), py::arg("angle"),
           "Steady servo command that holds `angle` [rad].")
      .def_property_readonly("faults", &Plant::faults);

  // Benchmark probes (private): the same work timed inside C++, for ratios measured in one process.
  m.def("_noop", [] {}, "A trivial function: the cost of a bare pybind11 call.");
  m.def(
      "_time_core_run",
      [](const py::object& scenario, std::optional<double> duration_s) {
        const Scenario s = scenario_arg(scenario);
        auto robot = unwrap(Manipulator::create(s));
        py::gil_scoped_release release;
        const auto start = std::chrono::steady_clock::now();
        double sink = 0.0;
        robot.run(duration_s.value_or(s.duration_s), [&](const Record& r) noexcept { sink += r.x; });
        const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
        return sink == sink ? wall : -wall;
      },
      py::arg("scenario"), py::arg("duration_s") = py::none(), "Seconds for robot.run() in C++ with a no-op sink.");
  m.def(
      "_time_plant_run",
      [](const py::object& scenario, long steps) {
        auto plant = unwrap(Plant::create(scenario_arg(scenario).robot.plant));
        plant.reset(kinematics::Pose<double>{}, {0.0, 0.0, 0.0, 0.0});
        robot::PlantInputs<double> in;
        in.voltage_right = 1.0;
        in.voltage_left = 0.8;
        in.servo_command = {1000.0, 1000.0, 1000.0, 1000.0};
        std::vector<double> out(static_cast<std::size_t>(steps) * 10);
        py::gil_scoped_release release;
        const auto start = std::chrono::steady_clock::now();
        for (long k = 0; k < steps; ++k) {
          plant.step(in);
          const auto& o = plant.outputs();
          double* row = out.data() + 10 * k;
          row[0] = o.wheel_speed_right;
          row[1] = o.wheel_speed_left;
          for (int j = 0; j < 4; ++j) row[2 + j] = o.joint_angle[j];
          row[6] = o.pose.x;
          row[7] = o.pose.y;
          row[8] = o.pose.theta;
          row[9] = o.pose.heading;
        }
        return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      },
      py::arg("scenario"), py::arg("steps"), "Seconds for workload W through RobotPlant in C++ (outputs stored).");

  m.attr("FAULT_NON_FINITE_INPUT") = static_cast<unsigned>(robot::kFaultNonFiniteInput);
  m.attr("FAULT_TOOL_POINT_UNAVAILABLE") = static_cast<unsigned>(robot::kFaultToolPointUnavailable);
  m.attr("FAULT_NON_FINITE_STATE") = static_cast<unsigned>(robot::kFaultNonFiniteState);
}

}  // namespace mobarm::bindings
