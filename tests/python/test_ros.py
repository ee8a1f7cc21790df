# SPDX-License-Identifier: BSD-3-Clause
"""The run as an MCAP file of ROS 2 messages, read back with an independent decoder: messages
serialised by rosbags' CDR writer, decoded by mcap-ros2-support's own CDR reader."""
from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

import mobarm
from mobarm import ros, urdf

pytest.importorskip("mcap_ros2")
from mcap.reader import make_reader  # noqa: E402
from mcap_ros2.decoder import DecoderFactory  # noqa: E402
from tolerances import DOZENS_OF_ROUNDINGS, FEW_ROUNDINGS


@pytest.fixture(scope="module")
def paper_log(tmp_path_factory):
    # The paper's scenario to the arm's first targets, with one push of its own.
    scenario = {**mobarm.load_scenario("paper"), "duration_s": 110.0, "pushes": [[2.0, 0.05, -0.02]]}
    result = mobarm.run(scenario, decimation=1000)
    path = result.to_mcap(tmp_path_factory.mktemp("mcap") / "paper.mcap")
    messages: dict[str, list] = {}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        schemas = {}
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            schemas[channel.topic] = (schema.name, channel.message_encoding)
            messages.setdefault(channel.topic, []).append((message.log_time, decoded))
    return result, messages, schemas


def test_every_topic_has_its_ros_type_and_cdr(paper_log):
    _, messages, schemas = paper_log
    assert set(messages) == set(ros.TOPICS)
    for topic, kind in ros.TOPICS.items():
        assert schemas[topic] == (kind, "cdr"), topic


def test_every_signal_comes_back_bit_for_bit_at_its_simulated_time(paper_log):
    result, messages, _ = paper_log
    n = len(result)
    stamps = np.rint(result.time * 1e9).astype(np.int64)
    joints = messages["/joint_states"]
    assert len(joints) == n
    for k, (t, m) in enumerate(joints):
        assert t == stamps[k] and m.header.stamp.sec * 10**9 + m.header.stamp.nanosec == stamps[k]
        assert list(m.name) == list(ros.JOINT_NAMES)
        assert np.array_equal(m.position, np.r_[result.joint_angle[k], result.wheel_angle[k]])
        assert np.array_equal(m.velocity[4:], result.wheel_speed[k]) and np.all(np.isnan(m.velocity[:4]))
    odom = messages["/odom"]
    for k, (t, m) in enumerate(odom):
        assert (m.header.frame_id, m.child_frame_id) == ("odom", "base_link")
        p, q = m.pose.pose.position, m.pose.pose.orientation
        assert (p.x, p.y, p.z) == (result.pose[k, 0], result.pose[k, 1], 0.0)
        assert (q.z, q.w) == (math.sin(result.pose[k, 3] / 2), math.cos(result.pose[k, 3] / 2))
        assert (m.twist.twist.linear.x, m.twist.twist.angular.z) == tuple(result.twist[k])
    modes = [m.data for _, m in messages["/mode"]]
    assert modes[0] == "driving" and "arm" in modes
    changes = 1 + int(np.count_nonzero(np.diff(result.mode.astype(int))))
    assert len(modes) == changes
    (t, push), = messages["/pushes"]
    assert t == 2 * 10**9 and (push.vector.x, push.vector.y) == (0.05, -0.02) and push.header.frame_id == "odom"
    (_, description), = messages["/robot_description"]
    assert description.data == urdf.urdf(result.scenario)
    # The commanded twist is eq. 4 of the wheel references.
    s = result.scenario
    for k, (_, m) in enumerate(messages["/cmd_vel"]):
        right = s["drive.wheel_radius_right_m"] * result.wheel_reference[k, 0]
        left = s["drive.wheel_radius_left_m"] * result.wheel_reference[k, 1]
        assert m.linear.x == (right + left) / 2
        assert m.angular.z == (right - left) / (2 * s["drive.half_track_m"])


def test_the_tf_tree_is_complete_at_every_timestamp_and_puts_the_tool_where_the_run_measured_it(paper_log):
    result, messages, _ = paper_log
    model = urdf.robot_model(result.scenario)
    (_, static), = messages["/tf_static"]
    fixed = {(t.header.frame_id, t.child_frame_id) for t in static.transforms}
    assert fixed == {(j.parent, j.child) for j in model.joints if j.kind == "fixed"}
    links_below_base = {j.child for j in model.joints if j.name not in ("base_x", "base_y", "base_yaw")}
    for k, (t, m) in enumerate(messages["/tf"]):
        parents = {tf.child_frame_id: tf for tf in m.transforms}
        parents.update({tf.child_frame_id: tf for tf in static.transforms})
        assert set(parents) == links_below_base | {"base_link"}
        assert all(tf.header.stamp.sec * 10**9 + tf.header.stamp.nanosec == t for tf in m.transforms)

        def to_odom(frame):
            matrix = np.eye(4)
            while frame != "odom":
                tf = parents[frame]
                r, q = tf.transform.translation, tf.transform.rotation
                x, y, z, w = q.x, q.y, q.z, q.w
                local = np.eye(4)
                local[:3, :3] = [[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                                 [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                                 [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]]
                local[:3, 3] = (r.x, r.y, r.z)
                matrix = local @ matrix
                frame = tf.header.frame_id
            return matrix

        # The tool frame through the whole chain is the run's tool point in the world (the
        # chassis' z = 0 at the axle), to rounding.
        if k % 10 == 0:
            tool = to_odom("tool")[:3, 3]
            np.testing.assert_allclose(tool, result.tool_world[k], atol=1e-9)


def test_the_quaternions_are_those_of_the_rotations():
    rng = np.random.default_rng(1)
    angles = rng.uniform(-math.pi, math.pi, (500, 3))
    # Rotations about every axis, including the half turns where w is 0.
    angles[:4] = [[math.pi, 0, 0], [0, math.pi, 0], [0, 0, math.pi], [math.pi / 2, math.pi, 0]]
    rotation = np.stack([urdf._rotation_rpy(a) for a in angles])
    q = ros._quaternions(rotation)
    assert np.allclose(np.linalg.norm(q, axis=1), 1.0, atol=FEW_ROUNDINGS)
    x, y, z, w = q.T
    back = np.stack([np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
                     np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
                     np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1)], 1)
    np.testing.assert_allclose(back, rotation, atol=DOZENS_OF_ROUNDINGS)


def test_mobarm_run_writes_the_mcap_into_the_output_folder(tmp_path):
    out = tmp_path / "run"
    done = subprocess.run([sys.executable, "-m", "mobarm", "run", "paper", "--set", "duration_s=2", "--decimation",
                           "500", "--out", str(out), "--mcap", "paper.mcap"], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert (out / "paper.mcap").stat().st_size > 0
    bad = subprocess.run([sys.executable, "-m", "mobarm", "run", "paper", "--set", "duration_s=2", "--out",
                          str(tmp_path / "other"), "--mcap", "paper.bag"], capture_output=True, text=True)
    assert bad.returncode != 0 and "--mcap 'paper.bag'" in bad.stderr
    assert not (tmp_path / "other").exists()  # refused before anything ran


def test_a_rosbag2_folder_that_rosbags_reads_with_its_own_reader(tmp_path):
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    result = mobarm.run({**mobarm.load_scenario("paper"), "duration_s": 3.0}, decimation=100)
    folder = ros.write_rosbag2(result, tmp_path / "paper_bag")
    assert sorted(p.name for p in folder.iterdir()) == ["metadata.yaml", "paper_bag_0.mcap"]
    with AnyReader([folder], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as reader:
        kinds = {c.topic: c.msgtype for c in reader.connections}
        assert kinds == ros.TOPICS
        assert reader.message_count == sum(c.msgcount for c in reader.connections)
        # rosbags ends a bag one nanosecond past its last message.
        assert reader.start_time == 0 and reader.end_time == round(result.time[-1] * 1e9) + 1
        joints = [c for c in reader.connections if c.topic == "/joint_states"]
        positions = [reader.deserialize(raw, c.msgtype).position for c, _, raw in reader.messages(connections=joints)]
    assert np.array_equal(np.array(positions), np.c_[result.joint_angle, result.wheel_angle])
    with pytest.raises(ValueError, match="exists"):
        ros.write_rosbag2(result, folder)  # never over an existing bag
    for bad in ("", 3, None, b"bag"):
        with pytest.raises(ValueError, match="folder = "):
            ros.write_rosbag2(result, bad)
    with pytest.raises(ValueError, match="path = "):
        result.to_mcap(tmp_path)  # a folder, not a file


def test_the_arm_setpoints_are_ros2_control_forward_commands(paper_log):
    result, messages, _ = paper_log
    arm = messages["/arm_controller/commands"]
    assert len(arm) == len(result)
    for k, (_, m) in enumerate(arm):
        assert [(d.label, d.size, d.stride) for d in m.layout.dim] == [("joints", 4, 4)]
        assert np.array_equal(m.data, result.joint_reference[k])


def _messages(path):
    with open(path, "rb") as f:
        return [(c.topic, m.log_time, m.data) for _, c, m in make_reader(f).iter_messages()]


@pytest.mark.parametrize("decimation", [1, 7])
def test_a_streamed_run_is_the_whole_run_message_for_message(tmp_path, monkeypatch, decimation):
    """Chunks of 1,000 records (monkeypatched from 32,768): mode changes, a push and the arm's
    targets fall in different chunks, and the stream is the same bytes as the run written whole."""
    monkeypatch.setattr(ros.records, "CHUNK_RECORDS", 1000)
    scenario = mobarm.load_scenario("paper", waypoints=[[0.0, 0.0], [0.02, 0.0]], duration_s=4.5,
                                    pushes=[[0.3, 0.02, -0.01]])
    whole = mobarm.run(scenario, decimation=decimation).to_mcap(tmp_path / "whole.mcap")
    heard = []
    streamed = ros.stream_mcap(scenario, tmp_path / "streamed.mcap", decimation=decimation, progress=heard.append)
    a, b = _messages(whole), _messages(streamed)
    assert a == b
    assert {t for t, _, _ in a} >= {"/mode", "/pushes", "/arm_controller/commands"}
    assert len(heard) == -(-45_000 // (1000 // decimation * decimation)) and "100.0 %" in heard[-1]


@pytest.mark.parametrize("kwargs, message", [
    ({"duration_s": float("nan")}, "duration_s = nan: must be finite"),
    ({"duration_s": float("inf")}, "duration_s = inf: must be finite"),
    ({"duration_s": -1.0}, "duration_s = -1.0: must be > 0"),
    ({"duration_s": 0.0}, "duration_s = 0.0: must be > 0"),
    ({"duration_s": 5e-324}, "duration_s = 5e-324: shorter than one tick"),
    ({"duration_s": 1e308}, r"duration_s = 1e\+308: at most"),
    ({"duration_s": True}, "duration_s = True: expected a number"),
    ({"duration_s": "1"}, "duration_s = '1': expected a number"),
    ({"decimation": 0}, r"decimation = 0: must lie in \[1, "),
    ({"decimation": 1.5}, "decimation = 1.5: expected a whole number"),
    ({"decimation": True}, "decimation = True: expected a whole number"),
    ({"decimation": 2**70}, r"decimation = 1180591620717411303424: must lie in"),
])
def test_stream_arguments_are_checked_by_name_and_nothing_is_written(tmp_path, kwargs, message):
    with pytest.raises(ValueError, match=message):
        ros.stream_mcap("paper", tmp_path / "x.mcap", **kwargs)
    assert not list(tmp_path.iterdir())


def test_a_cancelled_stream_leaves_nothing(tmp_path, monkeypatch):
    import threading

    monkeypatch.setattr(ros.records, "CHUNK_RECORDS", 1000)
    stop = threading.Event()
    with pytest.raises(mobarm.Cancelled):
        ros.stream_mcap("paper", tmp_path / "x.mcap", progress=lambda _: stop.set(), cancel=stop)
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("args, message", [
    (["--stream"], "--stream writes the run as it goes into --mcap FILE.mcap"),
    (["--stream", "--mcap", "x.mcap", "--view", "v.html"], "--stream keeps no run in memory, so --view"),
    (["--stream", "--mcap", "x.csv"], "--mcap 'x.csv': expected a file name ending in .mcap"),
    (["--stream", "--mcap", "x.mcap", "--decimation", "0"], r"--decimation 0: must lie in"),
])
def test_run_stream_refuses_what_it_cannot_do(tmp_path, args, message):
    out = tmp_path / "out"
    done = subprocess.run([sys.executable, "-m", "mobarm", "run", "paper", "--out", str(out), *args],
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 2 and message in done.stderr, done.stderr
    assert not out.exists()


def test_run_stream_writes_only_the_mcap(tmp_path):
    out = tmp_path / "out"
    done = subprocess.run([sys.executable, "-m", "mobarm", "run", "paper", "--set", "duration_s=0.5", "--out", str(out),
                           "--mcap", "paper.mcap", "--stream", "--decimation", "5"],
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    assert [p.name for p in out.iterdir()] == ["paper.mcap"]
    assert _messages(out / "paper.mcap") == _messages(
        mobarm.run(mobarm.load_scenario("paper", duration_s=0.5), decimation=5).to_mcap(tmp_path / "w.mcap"))


def _message_path(path, messages):
    """Foxglove's message path /topic.field[i].field on the first decoded message of the topic."""
    import re

    topic = max((t for t in messages if path == t or path.startswith(t + ".")), key=len)
    value = messages[topic][-1][1]
    for name, index in re.findall(r"\.([A-Za-z_]\w*)(?:\[(\d+)\])?", path[len(topic):]):
        value = getattr(value, name)
        if index:
            value = value[int(index)]
    return topic, value


def test_the_foxglove_layout_names_only_what_the_log_has(paper_log):
    """docs/foxglove/mobarm_layout.json: every panel the layout places is configured, every topic
    and message path it reads resolves on the log's own messages (a number, or the mode's text),
    and the labels name the joints the arrays hold."""
    import json
    from pathlib import Path

    _, messages, _ = paper_log
    layout = json.loads((Path(__file__).resolve().parents[2] / "docs" / "foxglove" / "mobarm_layout.json").read_text())

    def leaves(node):
        return [node] if isinstance(node, str) else leaves(node["first"]) + leaves(node["second"])

    assert sorted(leaves(layout["layout"])) == sorted(layout["configById"])
    paths = 0
    for panel, config in layout["configById"].items():
        for layer in config.get("layers", {}).values():
            if "topic" in layer:
                assert layer["topic"] in ros.TOPICS, (panel, layer["topic"])
        for entry in config.get("paths", []) + ([config["xAxisPath"]] if "xAxisPath" in config else []):
            topic, value = _message_path(entry["value"], messages)
            assert isinstance(value, (float, str)), (panel, entry["value"], value)
            label = entry.get("label", "")
            if topic == "/joint_states" and label:
                index = int(entry["value"].rsplit("[", 1)[1][:-1])
                assert ros.JOINT_NAMES[index].startswith(label.split()[0].replace("right", "wheel_right")
                                                         .replace("left", "wheel_left")), (label, index)
            paths += 1
    assert paths >= 15
    assert layout["configById"]["3D!mobarm3d"]["followTf"] == "base_link"
