// SPDX-License-Identifier: BSD-3-Clause
// Learning tasks (host/tasks.hpp): the batch that mobarm.gym's single and vector environments step.
#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <string>
#include <string_view>

#include "common.hpp"
#include "mobarm/host/tasks.hpp"

namespace mobarm::bindings {
namespace {

using host::TaskBatch;
using host::TaskEnv;

struct PyBatch {
  TaskBatch batch;
  BusyFlag busy;
  // After an interrupted step the environments are part-way through a period: each must be
  // reset before the batch steps again.
  std::vector<char> interrupted;
  std::size_t interrupted_count = 0;
  explicit PyBatch(TaskBatch&& b) : batch(std::move(b)), interrupted(batch.size(), 0) {}
  BusyFlag::Hold hold() { return {busy, "TaskBatch"}; }
};

template <class T>
py::array view(const py::object& owner, std::vector<T>& v, std::vector<py::ssize_t> shape, const py::dtype& dtype) {
  py::array a(dtype, shape, v.data(), owner);
  py::detail::array_proxy(a.ptr())->flags &= ~py::detail::npy_api::NPY_ARRAY_WRITEABLE_;
  return a;
}

std::size_t env_index(const PyBatch& b, const py::object& i) {
  return static_cast<std::size_t>(count_arg("env", i, 0, static_cast<std::int64_t>(b.batch.size()) - 1));
}

}  // namespace

void bind_tasks(py::module_& m) {
  m.attr("TASK_NAMES") = names_tuple(host::kTaskNames);
  m.attr("COMMAND_LEVELS") = names_tuple(robot::kCommandLevelNames);
  m.attr("ACTION_SIZE") = TaskEnv::kActionSize;
  m.def(
      "task_state_fields",
      [] {
        py::list out;
        std::apply(
            [&](const auto&... f) {
              const auto one = [&](const auto& field) {
                py::list labels;
                for (auto l : field.labels)
                  if (!l.empty()) labels.append(std::string(l));
                out.append(py::make_tuple(std::string(field.name), std::string(field.unit),
                                          std::string(field.description), labels));
              };
              (one(f), ...);
            },
            host::task_state_fields());
        return out;
      },
      "The fields of a task environment's state (TaskBatch.state) as (name, unit, description,\n"
      "component labels).");
  // The task options TaskBatch takes beyond the scenario, task, level, size and engine (the
  // keyword arguments below): what mobarm.gym's **options may name.
  m.attr("TASK_OPTIONS") =
      py::make_tuple("max_steps", "max_voltage_v", "max_wheel_speed_rad_s", "max_speed_m_s", "max_turn_rad_s",
                     "gripper_max_rad", "goal_radius_m", "tool_range_m", "pushes");
  py::class_<PyBatch>(m, "TaskBatch",
                      "N task environments stepped in one call in C++ (the GIL released, split over threads),\n"
                      "next-step autoreset; what mobarm.gym wraps. See host/task_episode.hpp for tasks, actions and\n"
                      "rewards.")
      .def(py::init([](const py::object& scenario, const py::object& task, const py::object& command_level,
                       const py::object& num_envs, const py::object& control_ticks, const py::object& max_steps,
                       const py::object& max_voltage_v, const py::object& max_wheel_speed_rad_s,
                       const py::object& max_speed_m_s, const py::object& max_turn_rad_s,
                       const py::object& gripper_max_rad, const py::object& goal_radius_m,
                       const py::object& tool_range_m, const py::object& pushes, const py::object& autoreset,
                       const py::object& engine_name) {
             host::TaskOptions o;
             o.task = *host::task_by_name(choice_arg("task", task, host::kTaskNames));
             constexpr std::array<std::string_view, 3> kLevels{"plant_inputs", "setpoints", "task"};
             o.level = *robot::command_level_by_name(choice_arg("command_level", command_level, kLevels));
             o.control_ticks = count_arg("control_ticks", control_ticks, 1, std::int64_t{1} << 40);
             o.max_steps = count_arg("max_steps", max_steps, 0, std::int64_t{1} << 40);
             o.max_voltage_v = real_arg("max_voltage_v", max_voltage_v);
             o.max_wheel_speed_rad_s = real_arg("max_wheel_speed_rad_s", max_wheel_speed_rad_s);
             o.max_speed_m_s = real_arg("max_speed_m_s", max_speed_m_s);
             o.max_turn_rad_s = real_arg("max_turn_rad_s", max_turn_rad_s);
             o.gripper_max_rad = real_arg("gripper_max_rad", gripper_max_rad);
             o.goal_radius_m = real_arg("goal_radius_m", goal_radius_m);
             o.tool_range_m = real_arg("tool_range_m", tool_range_m);
             o.pushes = bool_arg("pushes", pushes);
             const auto n = static_cast<std::size_t>(count_arg("num_envs", num_envs, 1, std::int64_t{1} << 20));
             const auto e = *host::engine_by_name(choice_arg("engine", engine_name, host::kEngineNames));
             const bool reset_next = bool_arg("autoreset", autoreset);
             return std::make_unique<PyBatch>(unwrap(TaskBatch::create(scenario_arg(scenario), o, n, reset_next, e)));
           }),
           py::arg("scenario") = "paper", py::kw_only(), py::arg("task") = "reach",
           py::arg("command_level") = "setpoints", py::arg("num_envs") = 1, py::arg("control_ticks") = 200,
           py::arg("max_steps") = 0, py::arg("max_voltage_v") = 12.0, py::arg("max_wheel_speed_rad_s") = 30.0,
           py::arg("max_speed_m_s") = 0.4, py::arg("max_turn_rad_s") = 1.5,
           py::arg("gripper_max_rad") = 1.5707963267948966, py::arg("goal_radius_m") = 2.0,
           py::arg("tool_range_m") = 0.1, py::arg("pushes") = false, py::arg("autoreset") = true,
           py::arg("engine") = "exact")
      .def_property_readonly("num_envs", [](const PyBatch& b) { return b.batch.size(); })
      .def_property_readonly(
          "engine", [](const PyBatch& b) { return std::string(host::engine_name(b.batch.engine())); },
          "'exact' (one MobileManipulator per environment) or 'batched' (16 at a time in vector lanes).")
      .def_property_readonly("observation_size", [](const PyBatch& b) { return b.batch.observation_size(); })
      .def_property_readonly("observation_bounds",
                             [](const PyBatch& b) {
                               const auto n = b.batch.observation_size();
                               py::array_t<float> low{static_cast<py::ssize_t>(n)}, high{static_cast<py::ssize_t>(n)};
                               b.batch.prototype().observation_bounds(low.mutable_data(), high.mutable_data());
                               return py::make_tuple(low, high);
                             })
      .def_property_readonly("max_steps", [](const PyBatch& b) { return b.batch.prototype().max_steps(); })
      .def_property_readonly("control_period_s",
                             [](const PyBatch& b) { return b.batch.prototype().control_period_s(); })
      .def(
          "seed",
          [](PyBatch& b, const py::object& i, const py::object& seed) {
            const auto env = env_index(b, i);
            const auto value = count_arg("seed", seed, 0, std::numeric_limits<std::int64_t>::max());
            const auto hold = b.hold();
            b.batch.seed(env, static_cast<std::uint64_t>(value));
          },
          py::arg("env"), py::arg("seed"), "Seeds environment `env`'s generator (0 <= seed < 2**63).")
      .def(
          "reset",
          [](PyBatch& b, const py::object& i) {
            const auto env = env_index(b, i);
            const auto hold = b.hold();
            b.batch.reset(env);
            if (b.interrupted[env]) {
              b.interrupted[env] = 0;
              --b.interrupted_count;
            }
          },
          py::arg("env"), "A new episode in environment `env`; its observation row is updated.")
      .def(
          "step",
          [](PyBatch& b, const py::object& actions, const py::object& threads) {
            const auto a = rows_of(actions, "actions (num_envs, 6)", TaskEnv::kActionSize);
            const auto n = static_cast<py::ssize_t>(b.batch.size());
            if (a.shape(0) != n)
              throw ParameterError(
                  Error{ErrorCode::kWrongSize, "actions rows (num_envs)", double(a.shape(0)), double(n)});
            const double* p = a.data();
            for (py::ssize_t k = 0; k < n * py::ssize_t(TaskEnv::kActionSize); ++k)
              if (!(p[k] >= -1.0 && p[k] <= 1.0))  // NaN fails too
                throw BadArgument("actions[" + std::to_string(k / TaskEnv::kActionSize) + ", " +
                                  std::to_string(k % TaskEnv::kActionSize) + "] = " + shown(py::float_(p[k])) +
                                  ": must lie in [-1, 1]");
            const auto count = static_cast<unsigned>(count_arg("threads", threads, 0, 4096));
            const auto hold = b.hold();
            if (b.interrupted_count != 0)
              throw BadArgument(
                  "TaskBatch.step: the last step was interrupted part-way; reset every environment "
                  "first (" +
                  std::to_string(b.interrupted_count) + " not reset yet)");
            Interruption interruption;
            auto last_poll = std::chrono::steady_clock::now();
            bool finished = false;
            {
              py::gil_scoped_release release;
              // Signals reach the main thread only (worker 0); the GIL is taken at most every 20 ms.
              finished = b.batch.step(p, count, [&](unsigned worker) {
                if (worker != 0) return false;
                const auto now = std::chrono::steady_clock::now();
                if (now - last_poll < std::chrono::milliseconds(20)) return false;
                last_poll = now;
                return interruption.poll();
              });
            }
            if (!finished) {
              std::fill(b.interrupted.begin(), b.interrupted.end(), 1);
              b.interrupted_count = b.interrupted.size();
              interruption.raise("TaskBatch.step");
            }
          },
          py::arg("actions"), py::arg("threads") = 0,
          "Steps every environment with its row of actions in [-1, 1] (checked: NaN, a wrong shape or a\n"
          "value outside the range raise ParameterError naming the entry), on `threads` threads\n"
          "(0: one per core). Observations, rewards and flags are updated in place. Ctrl-C stops it within\n"
          "about 20 ms (KeyboardInterrupt); the environments must then be reset before the next step.")
      .def_property_readonly("observations",
                             [](py::object self) {
                               auto& b = self.cast<PyBatch&>().batch;
                               return view(self, b.observations(),
                                           {py::ssize_t(b.size()), py::ssize_t(b.observation_size())},
                                           py::dtype::of<float>());
                             })
      .def_property_readonly("rewards",
                             [](py::object self) {
                               auto& b = self.cast<PyBatch&>().batch;
                               return view(self, b.rewards(), {py::ssize_t(b.size())}, py::dtype::of<double>());
                             })
      .def_property_readonly("terminated",
                             [](py::object self) {
                               auto& b = self.cast<PyBatch&>().batch;
                               return view(self, b.terminated(), {py::ssize_t(b.size())}, py::dtype("bool"));
                             })
      .def_property_readonly("truncated",
                             [](py::object self) {
                               auto& b = self.cast<PyBatch&>().batch;
                               return view(self, b.truncated(), {py::ssize_t(b.size())}, py::dtype("bool"));
                             })
      .def(
          "state",
          [](PyBatch& b, const py::object& i) {
            const auto env = env_index(b, i);
            const auto hold = b.hold();
            const auto r = b.batch.state(env);
            py::dict d;
            std::apply([&](const auto&... f) { ((d[std::string(f.name).c_str()] = r.*(f.member)), ...); },
                       host::task_state_fields());
            return d;
          },
          py::arg("env"),
          "The robot's state in environment `env` (for rendering and inspection): one key per field of\n"
          "host::task_state_fields() (task_state_fields()).");
}

}  // namespace mobarm::bindings
