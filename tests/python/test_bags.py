# SPDX-License-Identifier: BSD-3-Clause
"""Real robots' logs as inputs: identification from a ROS 2 bag (MCAP and SQLite3 rosbag2), its
round trip through a simulated robot with plant parameters used nowhere else, and hostile bags."""
from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

import mobarm
from mobarm.bags import BagError, read_signals
from mobarm.sysid import LogError, identify, simulate_log

pytest.importorskip("rosbags")
pytest.importorskip("mcap")

from rosbags.rosbag2 import StoragePlugin, Writer  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402

STORE = get_typestore(Stores.ROS2_HUMBLE)
T = STORE.types
# A wheel and a servo used by no other test: DC gain 3.75 (rad/s)/V, poles -1.65 and -4.85 1/s,
# a 7 ms dead time; a servo of gain 9e-4 rad per unit, 20 ms lag, 15.7 ms dead time.
WHEEL = {"wheel.b0": 30.0, "wheel.a1": 6.5, "wheel.a0": 8.0, "wheel.delay_s": 0.007}
SERVO = {"servo.gain": 0.0009, "servo.time_constant_s": 0.02, "servo.delay_s": 0.0157}
WHEEL_SIGNALS = {"input": "/wheel_right/voltage@V", "output": "/joint_states:velocity[wheel_right]"}


def _poles(a1, a0):
    return np.sort(np.roots([1.0, a1, a0]).real)


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "mobarm", *map(str, args)], capture_output=True, text=True,
                          timeout=600)


def test_wheel_round_trip_recovers_the_plant_from_an_mcap_bag_through_the_cli(tmp_path):
    scenario = mobarm.load_scenario("paper", **WHEEL)
    bag = simulate_log(tmp_path / "wheel.mcap", "wheel", scenario, output="speed_rad_s", noise=0.05, seed=11)
    out = tmp_path / "fit"
    done = _cli("identify", "--bag", bag, "--model", "wheel", "--dead-time", "--input", WHEEL_SIGNALS["input"],
                "--output", WHEEL_SIGNALS["output"], "--out", out)
    assert done.returncode == 0, done.stderr
    block = mobarm.load_scenario(str(out / "wheel_wheel.toml"))
    assert block["wheel.b0"] / block["wheel.a0"] == pytest.approx(30.0 / 8.0, rel=0.02)
    np.testing.assert_allclose(_poles(block["wheel.a1"], block["wheel.a0"]), _poles(6.5, 8.0), rtol=0.05)
    ident = identify(bag, "wheel", dead_time=True, **WHEEL_SIGNALS)
    assert abs(ident.parameters["delay_s"] - 0.007) <= ident.log.sample_period_s
    assert (out / "wheel_wheel_fit.png").stat().st_size > 10_000


def test_servo_round_trip_recovers_gain_lag_and_dead_time_within_one_sample(tmp_path):
    scenario = mobarm.load_scenario("paper", **SERVO)
    bag = simulate_log(tmp_path / "servo.mcap", "servo", scenario, noise=0.001, seed=12)
    ident = identify(bag, "servo", input="/theta1/command@command", output="/joint_states:position[theta1]")
    assert ident.static_gain == pytest.approx(0.0009, rel=0.02)
    assert ident.parameters["time_constant_s"] == pytest.approx(0.02, rel=0.05)
    assert abs(ident.parameters["delay_s"] - 0.0157) <= ident.log.sample_period_s


def test_encoder_positions_on_edges_are_fitted_as_counts(tmp_path):
    scenario = mobarm.load_scenario("paper", **{k: v for k, v in WHEEL.items() if k != "wheel.delay_s"})
    bag = simulate_log(tmp_path / "counts.mcap", "wheel", scenario, noise=0.002, seed=13)
    ident = identify(bag, "wheel", input="/wheel_right/voltage@V",
                     output="/joint_states:position[wheel_right]@counts", edges_per_revolution=40)
    assert ident.static_gain == pytest.approx(3.75, rel=0.02)
    assert "count_phase_rad" in ident.parameters
    with pytest.raises(LogError, match=r"not on an edge of a 64-edge encoder"):
        identify(bag, "wheel", input="/wheel_right/voltage@V", output="/joint_states:position[wheel_right]@counts",
                 edges_per_revolution=64)


def _copy_to_sqlite(mcap_path, folder, *, transform=None):
    """The bag's messages into a SQLite3 rosbag2 folder written by rosbags' own writer;
    `transform(topic, k, ns, message)` returns (ns, message) or None to drop one."""
    from rosbags.highlevel import AnyReader

    with AnyReader([mcap_path]) as reader, Writer(folder, version=8, storage_plugin=StoragePlugin.SQLITE3) as w:
        conns = {c.topic: w.add_connection(c.topic, c.msgtype, typestore=STORE) for c in reader.connections}
        counts = dict.fromkeys(conns, 0)
        for c, ns, raw in reader.messages():
            message = reader.deserialize(raw, c.msgtype)
            k = counts[c.topic]
            counts[c.topic] += 1
            changed = (ns, message) if transform is None else transform(c.topic, k, ns, message)
            if changed is None:
                continue
            ns, message = changed
            w.write(conns[c.topic], ns, STORE.serialize_cdr(message, c.msgtype))
    return folder


def test_a_sqlite3_rosbag2_folder_gives_the_same_fit_as_its_mcap(tmp_path):
    scenario = mobarm.load_scenario("paper", **WHEEL)
    bag = simulate_log(tmp_path / "wheel.mcap", "wheel", scenario, output="speed_rad_s", noise=0.05, seed=14)
    folder = _copy_to_sqlite(bag, tmp_path / "wheel_sqlite")
    a = identify(bag, "wheel", **WHEEL_SIGNALS)
    b = identify(folder, "wheel", **WHEEL_SIGNALS)
    assert b.parameters == pytest.approx(a.parameters, rel=1e-9)
    np.testing.assert_array_equal(a.log.time_s, b.log.time_s)


def _wheel_bag(tmp_path, name="good", *, input_topic="/wheel_right/voltage", period_s=0.01, n=400,
               stamps=None, values=None, volts=6.0, input_type="std_msgs/msg/Float64"):
    """A hand-made step-test bag (rosbags' writer, SQLite3): the input topic at each change, the
    output a JointState of wheel_right's velocity; `stamps`/`values` override the output's."""
    folder = tmp_path / name
    t = np.arange(n) * period_s if stamps is None else np.asarray(stamps, dtype=float)
    speed = volts * 3.2 * (1 - np.exp(-np.maximum(t - 0.5, 0) / 0.4)) if values is None else np.asarray(values)
    with Writer(folder, version=8, storage_plugin=StoragePlugin.SQLITE3) as w:
        cu = w.add_connection(input_topic, input_type, typestore=STORE)
        cy = w.add_connection("/joint_states", "sensor_msgs/msg/JointState", typestore=STORE)
        # In the bag's order, by nominal time: the outputs as the stamps list them (out of order if
        # the stamps are); the input at 0 and 0.5 s.
        messages = [(0.0, "u", 0.0), (0.5, "u", volts)]
        messages += [(k * period_s, "y", (int(round(tk * 1e9)), float(v))) for k, (tk, v) in enumerate(zip(t, speed))]
        for i, (nominal, kind, value) in enumerate(sorted(messages, key=lambda m: m[0])):
            if kind == "u":
                msg = T[input_type](data=value) if input_type == "std_msgs/msg/Float64" else \
                    T["geometry_msgs/msg/Twist"](linear=T["geometry_msgs/msg/Vector3"](x=value, y=0.0, z=0.0),
                                                angular=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0))
                w.write(cu, int(round(nominal * 1e9)) + i, STORE.serialize_cdr(msg, input_type))
            else:
                ns, v = value
                msg = T["sensor_msgs/msg/JointState"](
                    header=T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](
                        sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000), frame_id=""),
                    name=["wheel_right"], position=np.array([0.0]), velocity=np.array([v]), effort=np.zeros(0))
                w.write(cy, int(round(nominal * 1e9)) + i, STORE.serialize_cdr(msg, "sensor_msgs/msg/JointState"))
    return folder


def test_a_hand_made_bag_identifies(tmp_path):
    ident = identify(_wheel_bag(tmp_path), "wheel", **WHEEL_SIGNALS)
    assert ident.fit_percent > 99.9
    assert ident.static_gain == pytest.approx(3.2, rel=1e-3)


def _truncated(tmp_path):
    bag = simulate_log(tmp_path / "full.mcap", "wheel", output="speed_rad_s")
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(bag.read_bytes()[: bag.stat().st_size // 2])
    return cut


def _empty(tmp_path):
    p = tmp_path / "empty.mcap"
    p.write_bytes(b"")
    return p


def _no_messages(tmp_path):
    folder = tmp_path / "none"
    with Writer(folder, version=8, storage_plugin=StoragePlugin.SQLITE3) as w:
        w.add_connection("/wheel_right/voltage", "std_msgs/msg/Float64", typestore=STORE)
        w.add_connection("/joint_states", "sensor_msgs/msg/JointState", typestore=STORE)
    return folder


_T = np.arange(400) * 0.01
HOSTILE = {
    "empty file": (_empty, {}, r"empty\.mcap.*the file is empty"),
    "truncated": (_truncated, {}, r"cut\.mcap.*not a readable ROS bag.*truncated"),
    "no messages": (_no_messages, {}, r"topic /wheel_right/voltage \(input\) has no messages"),
    "missing topic": (lambda p: _wheel_bag(p), {"input": "/motor/voltage@V"},
                      r"no topic /motor/voltage for input \(topics: /joint_states \(sensor_msgs/msg/JointState\)"),
    "wrong schema (field)": (lambda p: _wheel_bag(p), {"output": "/joint_states:speed[wheel_right]"},
                             r"topic /joint_states message 0: sensor_msgs/msg/JointState has no field 'speed' "
                             r"\(fields: header, name, position, velocity, effort\)"),
    "wrong schema (type)": (lambda p: _wheel_bag(p, input_type="geometry_msgs/msg/Twist"), {},
                            r"topic /wheel_right/voltage message 0: geometry_msgs/msg/Twist has no 'data' field"),
    "unknown joint": (lambda p: _wheel_bag(p), {"output": "/joint_states:velocity[wheel_left]"},
                      r"topic /joint_states message 0: no 'wheel_left' in sensor_msgs/msg/JointState's name list"),
    "stamps go back": (lambda p: _wheel_bag(p, stamps=np.r_[_T[:200], _T[199] - 0.005, _T[201:]]), {},
                       r"topic /joint_states message 200: the stamp 1\.985000000 s goes back from 1\.990000000 s"),
    "stamps repeat": (lambda p: _wheel_bag(p, stamps=np.r_[_T[:100], _T[99], _T[101:]]), {},
                      r"topic /joint_states message 100: the stamp 0\.990000000 s repeats"),
    "a topic at 1 Hz": (lambda p: _wheel_bag(p, period_s=1.0, n=60), {},
                        r"sampled every 1 s \(1 Hz\), slower than the fitted model's dominant time constant"),
    "too few messages": (lambda p: _wheel_bag(p, period_s=1.0, n=10), {},
                         r"topic /joint_states \(output\) has 10 messages; at least 20 are needed"),
    "a gap": (lambda p: _wheel_bag(p, stamps=np.r_[_T[:150], _T[180:]]), {},
              r"topic /joint_states: a gap of 0\.31 s after message 149 \(t = 1\.49 s\)"),
    "unequal intervals": (lambda p: _wheel_bag(p, stamps=np.cumsum(np.tile([0.006, 0.014], 200))), {},
                          r"topic /joint_states: unequal intervals: \d+(\.\d+)? % of them differ from the median"),
    "not finite": (lambda p: _wheel_bag(p, values=np.r_[np.zeros(70), np.nan, np.ones(329)]), {},
                   r"topic /joint_states message 70 \(t = 0\.7 s\): velocity\[wheel_right\] = nan is not finite"),
    "rpm logged as rad/s": (lambda p: _wheel_bag(p, values=3000 * (1 - np.exp(-np.maximum(_T - 0.5, 0) / 0.4))), {},
                            r"topic /joint_states \(output\): velocity\[wheel_right\] reaches 2\d{3}(\.\d+)? rad/s, "
                            r"beyond the 2000 rad/s a robot like this reaches: is the unit rad/s right"),
    "millivolts as volts": (lambda p: _wheel_bag(p, volts=6000.0), {},
                            r"topic /wheel_right/voltage \(input\): data reaches 6000 V, beyond the 100 V"),
    "unit against the convention": (lambda p: _wheel_bag(p), {"output": "/joint_states:velocity[wheel_right]@rpm"},
                                    r"sensor_msgs/msg/JointState\.velocity is in rad/s by its convention \(REP 103\), "
                                    r"not rpm"),
    "untyped without a unit": (lambda p: _wheel_bag(p), {"input": "/wheel_right/voltage"},
                               r"std_msgs/msg/Float64\.data carries no unit: state it"),
    "wrong quantity": (lambda p: _wheel_bag(p), {"input": "/wheel_right/voltage@rad"},
                       r"input '/wheel_right/voltage@rad' is in rad: the wheel model's input is a voltage"),
}


@pytest.mark.parametrize("case", list(HOSTILE))
def test_hostile_bags_get_one_line_naming_the_topic_and_nothing_is_written(tmp_path, case):
    make, signals, message = HOSTILE[case]
    bag = make(tmp_path)
    signals = {**WHEEL_SIGNALS, **signals}
    with pytest.raises(LogError, match=message):
        identify(bag, "wheel", **signals)
    out = tmp_path / "out"
    done = _cli("identify", "--bag", bag, "--model", "wheel", "--input", signals["input"], "--output",
                signals["output"], "--out", out)
    assert done.returncode == 2, done.stdout
    assert len(done.stderr.strip().splitlines()) == 1, done.stderr
    assert "Traceback" not in done.stderr
    assert not out.exists()


@pytest.mark.parametrize("spec, message", [
    ("joint_states", "with a topic starting with '/'"),
    ("/", "with a topic starting with '/'"),
    ("/joint_states:position[", r"'position\[' is not NAME or NAME\[INDEX\]"),
    ("/joint_states:velocity@furlongs", "unknown unit 'furlongs'"),
    (3, "expected a string"),
    (None, "expected a string"),
])
def test_signal_names_are_checked(tmp_path, spec, message):
    with pytest.raises(BagError, match=message):
        read_signals(_wheel_bag(tmp_path), {"output": spec})


def test_index_out_of_range_and_a_non_bag(tmp_path):
    with pytest.raises(BagError, match=r"index 3 of velocity is out of range \(the array has 1 entries\)"):
        read_signals(_wheel_bag(tmp_path), {"output": "/joint_states:velocity[3]"})
    with pytest.raises(BagError, match="no such file or folder"):
        read_signals(tmp_path / "nothere.mcap", {"output": "/joint_states:velocity[0]"})
    with pytest.raises(ValueError, match="is a bag: name its input and output"):
        identify(_wheel_bag(tmp_path, "again"), "wheel")
    done = _cli("identify", "--bag", tmp_path / "again", "--model", "wheel")
    assert done.returncode == 2 and "--bag needs --input and --output" in done.stderr


def test_stamps_left_at_zero_are_read_by_receive_time(tmp_path):
    """A driver that leaves header stamps at zero: refused by header (every stamp repeats), read
    with time='log' (the bag's receive times, here the nominal ones)."""
    speed = 6.0 * 3.2 * (1 - np.exp(-np.maximum(_T - 0.5, 0) / 0.4))
    folder = _wheel_bag(tmp_path, stamps=np.zeros(400), values=speed)
    with pytest.raises(LogError, match="repeats"):
        identify(folder, "wheel", **WHEEL_SIGNALS)
    ident = identify(folder, "wheel", time="log", **WHEEL_SIGNALS)
    assert ident.static_gain == pytest.approx(3.2, rel=1e-3)
    with pytest.raises(LogError, match="time = 'wall'"):
        identify(folder, "wheel", time="wall", **WHEEL_SIGNALS)
