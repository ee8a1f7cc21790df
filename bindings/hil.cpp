// SPDX-License-Identifier: BSD-3-Clause
// Runs over the controller link (host/hil_simulator.hpp) and the link's frames (hil/protocol.hpp)
// for Python: mobarm.hil builds on these.  Marshalling only.
#include <cmath>
#include <cstdint>
#include <limits>
#include <memory>
#include <string>

#include "common.hpp"
#include "mobarm/hil/protocol.hpp"
#include "mobarm/host/hil_lines.hpp"
#include "mobarm/host/hil_simulator.hpp"
#include "mobarm/robot/robot_controller.hpp"
#include "runs.hpp"

namespace mobarm::bindings {
namespace {

using Record = robot::Signals<double>;

py::dict counters_dict(const hil::LinkCounters& c) {
  py::dict d;
  d["accepted"] = c.accepted;
  d["corrupted"] = c.corrupted;
  d["truncated"] = c.truncated;
  d["oversized"] = c.oversized;
  d["malformed"] = c.malformed;
  d["duplicated"] = c.duplicated;
  d["missing"] = c.missing;
  return d;
}

py::dict measurements_dict(const robot::PlantOutputs<float>& m) {
  py::dict d;
  robot::for_each_plant_field(robot::plant_output_fields<float>(), [&](const auto& f) {
    py::list values;
    for (const float v : f.get(m)) values.append(double(v));
    d[py::str(std::string(f.name))] = py::tuple(values);
  });
  return d;
}

py::dict frame_dict(const hil::Frame& f) {
  py::dict d;
  d["sequence"] = f.sequence;
  switch (f.type) {
    case hil::FrameType::kHello:
      d["type"] = "hello";
      d["version"] = f.hello.version;
      d["tick_ns"] = f.hello.tick_ns;
      d["servo_hold"] =
          py::make_tuple(f.hello.servo_hold[0], f.hello.servo_hold[1], f.hello.servo_hold[2], f.hello.servo_hold[3]);
      break;
    case hil::FrameType::kSensor:
      d["type"] = "sensor";
      d["tick"] = f.sensor.tick;
      d["flags"] = f.sensor.flags;
      d["encoder_count"] = py::make_tuple(f.sensor.encoder_count[0], f.sensor.encoder_count[1]);
      d["measurements"] = measurements_dict(f.sensor.measurements);
      break;
    case hil::FrameType::kActuator: {
      d["type"] = "actuator";
      d["tick"] = f.actuator.tick;
      const auto& in = f.actuator.inputs;
      d["voltages"] = py::make_tuple(in.voltage_right, in.voltage_left);
      d["servo_commands"] =
          py::make_tuple(in.servo_command[0], in.servo_command[1], in.servo_command[2], in.servo_command[3]);
      d["mode"] = std::string(control::mode_name(static_cast<control::Mode>(f.actuator.mode)));
      d["waypoint"] = f.actuator.waypoint;
      d["target"] = f.actuator.target;
      d["faults"] = f.actuator.faults;
      break;
    }
  }
  return d;
}

py::bytes wire_bytes(const hil::WireFrame& w) {
  return py::bytes(reinterpret_cast<const char*>(w.bytes.data()), w.size);
}

std::uint32_t u32_arg(const char* name, const py::handle& value) {
  return static_cast<std::uint32_t>(count_arg(name, value, 0, std::numeric_limits<std::uint32_t>::max()));
}

/// A finite number of seconds in [lo, hi] (lo > 0).
double seconds_arg(const char* name, const py::handle& value, double lo, double hi) {
  const double v = real_arg(name, value);
  if (!(v > 0.0)) throw ParameterError(Error{ErrorCode::kNotPositive, name, v});
  if (!(v >= lo && v <= hi)) throw ParameterError(Error{ErrorCode::kOutOfRange, name, v, lo, hi});
  return v;
}

/// A receiver for Python: bytes in, the frames it took out, its counts.
struct PyReader {
  hil::FrameReader reader;
};

}  // namespace

void bind_hil(py::module_& m) {
  m.attr("HIL_PROTOCOL_VERSION") = hil::kProtocolVersion;
  m.attr("HIL_MODES") = names_tuple(host::kHilModeNames);
  m.attr("HIL_MAX_FRAME_BYTES") = hil::kMaxFrameBytes;

  py::class_<PyReader>(m, "HilFrameReader",
                       "The receiving end of one direction of the controller link (C++ hil::FrameReader): feed\n"
                       "it the bytes the line delivers, in any pieces; it returns the frames that decoded, passed\n"
                       "their CRC, have their type's length and are new, and counts the rest by kind.")
      .def(py::init<>())
      .def(
          "feed",
          [](PyReader& r, const py::bytes& data) {
            const std::string bytes = data;
            py::list frames;
            for (const char c : bytes)
              if (r.reader.push(static_cast<std::uint8_t>(c)) == hil::Received::kFrame)
                frames.append(frame_dict(r.reader.frame()));
            return frames;
          },
          py::arg("data"), "Takes bytes off the line; returns the good new frames among them as dicts.")
      .def_property_readonly(
          "counters", [](const PyReader& r) { return counters_dict(r.reader.counters()); },
          "What it counted: accepted, corrupted, truncated, oversized, malformed, duplicated, missing.");

  m.def(
      "hil_encode_hello",
      [](const py::object& version, const py::object& tick_ns, const py::object& sequence) {
        hil::Hello h;
        h.version = static_cast<std::uint16_t>(count_arg("version", version, 0, 0xFFFF));
        h.tick_ns = u32_arg("tick_ns", tick_ns);
        return wire_bytes(hil::encode(h, u32_arg("sequence", sequence)));
      },
      py::arg("version") = hil::kProtocolVersion, py::arg("tick_ns") = 100'000, py::arg("sequence") = 0,
      "A hello frame as it goes on the line (COBS, CRC and delimiter).");
  m.def(
      "hil_encode_sensor",
      [](const py::object& tick, const py::object& sequence, const py::object& values) {
        const auto v = one_row(values, "measurements", static_cast<py::ssize_t>(hil::kMeasurementValues));
        robot::PlantOutputs<double> o;
        double* flat = &o.wheel_speed_right;  // the schema's components, in memory order (protocol.hpp)
        for (std::size_t i = 0; i < hil::kMeasurementValues; ++i) flat[i] = v[i];
        return wire_bytes(
            hil::encode_sensor<double>(u32_arg("tick", tick), 0, {0, 0}, o, u32_arg("sequence", sequence)));
      },
      py::arg("tick"), py::arg("sequence"), py::arg("measurements"),
      "A sensor frame as it goes on the line: `measurements` are the plant outputs' 14 components in\n"
      "their schema's order (plant_output_fields()).");

  m.def(
      "hil_run",
      [](const py::object& scenario, const py::object& line_arg, const py::object& mode_arg,
         const py::object& duration_s, const py::object& decimation_arg, const py::object& timeout_arg,
         const py::object& retry_arg, const py::object& handshake_arg, const py::object& period_arg,
         const py::object& overrun_arg, const py::object& priority_arg, const py::object& lock_arg,
         const py::object& cpu_arg, const py::object& max_record_bytes_arg, const py::object& cancel,
         const py::object& progress) {
        const robot::Scenario s = scenario_arg(scenario);
        Interruption interruption(cancel);
        auto sim = unwrap(host::HilSimulator::create(s));
        const double dt = sim.dt();
        host::HilOptions options;
        options.mode = choice_arg("mode", mode_arg, host::kHilModeNames) == "wall_clock" ? host::HilMode::kWallClock
                                                                                         : host::HilMode::kLockstep;
        const auto ticks = run_ticks_arg(duration_s, s.duration_s, dt);
        if (ticks > std::int64_t(std::numeric_limits<std::uint32_t>::max()))
          reject_argument("duration_s", duration_s, "at most 2^32 - 1 ticks (the frames' tick is 32 bits)");
        const std::int64_t decimation =
            count_arg("decimation", decimation_arg, 1, std::numeric_limits<std::int64_t>::max());
        // A day bounds every wait (beyond it a number is a mistake, not a timeout), a microsecond
        // every resend (below it a silent line would only be flooded) and the timeouts (a tick).
        constexpr double kDay = 86400.0;
        options.timeout_s = timeout_arg.is_none() ? (options.mode == host::HilMode::kWallClock ? 0.1 : 2.0)
                                                  : seconds_arg("timeout_s", timeout_arg, dt, kDay);
        options.retry_s = seconds_arg("retry_s", retry_arg, 1e-6, kDay);
        options.handshake_s = seconds_arg("handshake_s", handshake_arg, 1e-3, kDay);
        options.pacing = pacing_arg(dt, period_arg, overrun_arg, priority_arg, lock_arg, cpu_arg);
        if (options.mode == host::HilMode::kWallClock && options.pacing.period_s != dt)
          reject_argument("period_s", period_arg, "the scenario's dt in wall-clock mode (a frame every tick)");
        const double max_record_bytes = real_arg("max_record_bytes", max_record_bytes_arg);
        if (!progress.is_none() && !PyCallable_Check(progress.ptr()))
          reject_argument("progress", progress, "a callable taking the ticks run so far");
        const bool loopback = py::isinstance<py::str>(line_arg) && line_arg.cast<std::string>() == "loopback";
        int fd = -1;
        if (!loopback) {
          if (!py::isinstance<py::int_>(line_arg) || py::isinstance<py::bool_>(line_arg))
            reject_argument("line", line_arg, "an open file descriptor (an int) or 'loopback'");
          fd = static_cast<int>(count_arg("line", line_arg, 0, std::numeric_limits<int>::max()));
        }

        auto out = std::make_unique<RunResult>();
        out->scenario = s;
        out->summary = std::make_unique<host::RunSummary>(out->scenario);
        out->table.reserve(unwrap(host::SignalTable<double>::plan_rows(ticks, decimation, max_record_bytes)));
        host::HilStats st;
        host::RealtimeSetup setup;
        bool interrupted = false, progress_failed = false;  // set by stop(), read after the run
        {
          py::gil_scoped_release release;
          std::int64_t k = 0;
          auto sink = [&](const Record& r) {
            out->summary->operator()(r);
            if (k++ % decimation == 0) out->table.append(r);  // reserved: never reallocates
          };
          const std::int64_t progress_every = std::max<std::int64_t>(1, std::llround(1.0 / dt));
          auto stop = [&] {
            if (interruption.poll()) return interrupted = true;
            if (!progress.is_none() && k % progress_every == 0) {
              py::gil_scoped_acquire acquire;
              try {
                progress(k);
              } catch (py::error_already_set& e) {
                if (e.matches(PyExc_KeyboardInterrupt)) return interrupted = true;
                e.restore();
                return progress_failed = true;
              }
            }
            return false;
          };
          // Ctrl-C and `cancel` asked about every 10 ms of simulated time.
          const std::int64_t check_every = std::max<std::int64_t>(1, std::llround(0.01 / dt));
          if (options.mode == host::HilMode::kWallClock) setup = host::Pacer(options.pacing).prepare();
          if (loopback) {
            auto controller = robot::RobotController<float>::create(s);
            if (controller) {
              host::LoopbackLine<robot::RobotController<float>> line(controller.value(), sim.tick_ns());
              st = sim.run(line, ticks, options, sink, stop, check_every);
            } else {
              st.end = host::HilEnd::kRefused;
              st.message = describe(controller.error());
            }
          } else {
            host::make_raw(fd);  // a terminal in raw mode; a socket or a pipe needs none
            host::FdLine line(fd);
            st = sim.run(line, ticks, options, sink, stop, check_every);
          }
          if (options.mode == host::HilMode::kWallClock) host::Pacer(options.pacing).release(setup);
        }
        if (progress_failed) throw py::error_already_set();
        if (PyErr_Occurred()) {
          if (!PyErr_ExceptionMatches(PyExc_KeyboardInterrupt)) throw py::error_already_set();
          PyErr_Clear();
        }
        py::dict d;
        d["end"] = std::string(host::kHilEndNames[static_cast<std::size_t>(st.end)]);
        d["message"] = st.message;
        d["mode"] = std::string(host::kHilModeNames[static_cast<std::size_t>(options.mode)]);
        d["ticks"] = st.ticks;
        d["received"] = counters_dict(st.received);
        d["sent"] = st.sent;
        d["resent"] = st.resent;
        d["late"] = st.late;
        d["held"] = st.held;
        d["safe_stop_tick"] = st.safe_stop_tick;
        d["peer_version"] = st.peer_version;
        d["wall_s"] = st.wall_s;
        d["frames_per_s"] = st.frames_per_s;
        d["timeout_s"] = options.timeout_s;
        d["pacing"] = options.mode == host::HilMode::kWallClock
                          ? py::object(realtime_stats_dict(st.pacing, options.pacing, setup))
                          : py::object(py::none());
        d["interrupted"] = interrupted;
        return py::make_tuple(py::cast(std::move(out)), d);
      },
      py::arg("scenario"), py::arg("line"), py::arg("mode") = "lockstep", py::arg("duration_s") = py::none(),
      py::arg("decimation") = 1, py::arg("timeout_s") = py::none(), py::arg("retry_s") = 0.02,
      py::arg("handshake_s") = 5.0, py::arg("period_s") = py::none(), py::arg("overrun") = "catch_up",
      py::arg("priority") = 0, py::arg("lock_memory") = false, py::arg("cpu") = py::none(),
      py::arg("max_record_bytes") = host::kDefaultMaxRecordBytes, py::arg("cancel") = py::none(),
      py::arg("progress") = py::none(),
      "Runs the scenario's plant in C++ (GIL released) against a controller over the link\n"
      "(host/hil_simulator.hpp): `line` an open file descriptor (a serial port, a pseudo-terminal, a\n"
      "socket) or 'loopback' (the float controller in this process, through the same frames).\n"
      "Returns (RunResult, statistics).  mobarm.hil.run is the documented entry point.");
}

}  // namespace mobarm::bindings
