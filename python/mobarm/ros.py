# SPDX-License-Identifier: BSD-3-Clause
"""A run as a robotics log: an MCAP file with ROS 2 messages (CDR, with their schemas), which
Foxglove, rerun, PlotJuggler and ``ros2 bag`` open without a ROS installation.

Topics (REP 103 axes and units, REP 105 frames: ``odom`` fixed in the world, ``base_link`` at the
middle of the wheel axle), every message stamped with the simulated time of its record:

======================  ============================  ==================================================
topic                   type                          content
======================  ============================  ==================================================
``/joint_states``       sensor_msgs/JointState        servo and wheel angles; wheel speeds (servos: NaN)
``/odom``               nav_msgs/Odometry             the base pose and twist (odom -> base_link)
``/tf``                 tf2_msgs/TFMessage            odom -> base_link, the URDF's moving joints
``/tf_static``          tf2_msgs/TFMessage            the URDF's fixed joints, once
``/cmd_vel``            geometry_msgs/Twist           the twist the wheel references command (eq. 4)
``/mode``               std_msgs/String               the supervisor's mode, at each change
``/pushes``             geometry_msgs/Vector3Stamped  each push (dx, dy) in odom, at its time
``/robot_description``  std_msgs/String               the URDF (mobarm.urdf), once, latched
======================  ============================  ==================================================

The messages are serialised by rosbags' CDR serialiser into an ``mcap`` container; the tests read
them back with mcap-ros2-support's own CDR decoder (an independent implementation).
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ._files import atomic_path, output_file

__all__ = ["TOPICS", "JOINT_NAMES", "McapLog", "write_mcap", "write_rosbag2"]

#: Topic -> ROS 2 message type, in the order the file lists them.
TOPICS = {
    "/robot_description": "std_msgs/msg/String",
    "/tf_static": "tf2_msgs/msg/TFMessage",
    "/joint_states": "sensor_msgs/msg/JointState",
    "/odom": "nav_msgs/msg/Odometry",
    "/tf": "tf2_msgs/msg/TFMessage",
    "/cmd_vel": "geometry_msgs/msg/Twist",
    "/mode": "std_msgs/msg/String",
    "/pushes": "geometry_msgs/msg/Vector3Stamped",
}
#: The joint names of /joint_states, in the order of its arrays.
JOINT_NAMES = ("theta1", "theta2", "theta3", "gripper", "wheel_right", "wheel_left")
# The planar base of the URDF (world -> base_x_link -> base_y_link -> base_link) is odom -> base_link here.
_BASE_JOINTS = ("base_x", "base_y", "base_yaw")
# The topics published once, latched.
_LATCHED = ("/robot_description", "/tf_static")
# A latched topic in rosbag2's terms: its subscribers get the last message (transient local).
_LATCHED_QOS = ("- history: 3\n  depth: 0\n  reliability: 1\n  durability: 1\n  deadline:\n    sec: 2147483647\n"
                "    nsec: 4294967295\n  lifespan:\n    sec: 2147483647\n    nsec: 4294967295\n  liveliness: 1\n"
                "  liveliness_lease_duration:\n    sec: 2147483647\n    nsec: 4294967295\n"
                "  avoid_ros_namespace_conventions: false\n")


def _dependencies() -> tuple[Any, Any]:
    try:
        from mcap.writer import Writer
        from rosbags.typesys import Stores, get_typestore
    except ImportError as e:
        raise ImportError(f"writing MCAP needs the mcap and rosbags packages (pip install mcap rosbags): {e}") from None
    return Writer, get_typestore(Stores.ROS2_HUMBLE)


def _header(types: Any, ns: int, frame: str) -> Any:
    return types["std_msgs/msg/Header"](
        stamp=types["builtin_interfaces/msg/Time"](sec=int(ns // 1_000_000_000), nanosec=int(ns % 1_000_000_000)),
        frame_id=frame)


class McapLog:
    """An MCAP file of ROS 2 messages being written: `topics` (name -> type) registered with their
    schemas (latched ones with their QoS), then `put(topic, ns, message)` in time order; counts
    the messages per topic and the time span, for a rosbag2 folder's metadata."""

    def __init__(self, file: Any, topics: dict[str, str]) -> None:
        Writer, self.store = _dependencies()
        self.topics = topics
        self.writer = Writer(file)
        self.writer.start(profile="ros2", library="mobarm")
        self.channels = {}
        for topic, kind in topics.items():
            text, _ = self.store.generate_msgdef(kind, ros_version=2)
            schema = self.writer.register_schema(name=kind, encoding="ros2msg", data=text.encode())
            metadata = {"offered_qos_profiles": _LATCHED_QOS} if topic in _LATCHED else {}
            self.channels[topic] = self.writer.register_channel(topic=topic, message_encoding="cdr",
                                                                schema_id=schema, metadata=metadata)
        self.counts = dict.fromkeys(topics, 0)
        self.span: list[int | None] = [None, None]

    def put(self, topic: str, ns: int, message: Any) -> None:
        data = self.store.serialize_cdr(message, self.topics[topic])
        self.writer.add_message(channel_id=self.channels[topic], log_time=ns, publish_time=ns, data=bytes(data))
        self.counts[topic] += 1
        self.span[0] = ns if self.span[0] is None else min(self.span[0], ns)
        self.span[1] = ns if self.span[1] is None else max(self.span[1], ns)

    def header(self, ns: int, frame: str = "") -> Any:
        """A std_msgs/Header at `ns` in `frame`."""
        return _header(self.store.types, ns, frame)

    def finish(self) -> None:
        self.writer.finish()


def _quaternions(rotation: np.ndarray) -> np.ndarray:
    """(N, 3, 3) rotation matrices as (N, 4) unit quaternions (x, y, z, w), w >= 0 (Shepperd)."""
    m = rotation
    trace = m[:, 0, 0] + m[:, 1, 1] + m[:, 2, 2]
    q = np.empty((len(m), 4))
    # Each row from the largest of w, x, y, z: no division by a small number.
    candidates = np.stack([trace, m[:, 0, 0], m[:, 1, 1], m[:, 2, 2]], axis=1)
    pick = np.argmax(candidates, axis=1)
    for k, (i, j, l) in enumerate(((None, None, None), (0, 1, 2), (1, 2, 0), (2, 0, 1))):
        rows = pick == k
        if not np.any(rows):
            continue
        r = m[rows]
        if k == 0:
            s = np.sqrt(1.0 + trace[rows]) * 2
            q[rows] = np.stack([(r[:, 2, 1] - r[:, 1, 2]) / s, (r[:, 0, 2] - r[:, 2, 0]) / s,
                                (r[:, 1, 0] - r[:, 0, 1]) / s, 0.25 * s], axis=1)
        else:
            s = np.sqrt(1.0 + r[:, i, i] - r[:, j, j] - r[:, l, l]) * 2
            out = np.empty((int(rows.sum()), 4))
            out[:, i] = 0.25 * s
            out[:, j] = (r[:, j, i] + r[:, i, j]) / s
            out[:, l] = (r[:, l, i] + r[:, i, l]) / s
            out[:, 3] = (r[:, l, j] - r[:, j, l]) / s
            q[rows] = out
    q[q[:, 3] < 0] *= -1
    return q


def write_mcap(result: Any, path: str | Path) -> Path:
    """Writes `result` (a mobarm.Result) as an MCAP file of ROS 2 messages (see the module's
    header), whole or not at all; returns the path."""
    _write(result, path)
    return output_file("path", path)


def write_rosbag2(result: Any, folder: str | Path) -> Path:
    """Writes `result` as a rosbag2 folder: the MCAP file (`<folder name>_0.mcap`) and the
    `metadata.yaml` that ``ros2 bag info`` and rosbags read (format version 5: topics with their
    types, QoS and message counts, the file's time span).  The folder must not exist yet; it
    appears whole or not at all.  Returns the folder."""
    import os
    import shutil
    import tempfile

    from ._files import output_folder

    folder = output_folder("folder", folder)  # a folder path, inside a writable folder: checked first
    if folder.exists():
        raise ValueError(f"folder = {str(folder)!r}: exists (a rosbag2 folder is written new)")
    folder.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{folder.name}.", dir=folder.parent))
    try:
        name = f"{folder.name}_0.mcap"
        counts, span = _write(result, staging / name)
        start, end = span
        topics = "".join(
            f"    - topic_metadata:\n        name: {topic}\n        type: {kind}\n"
            f"        serialization_format: cdr\n        offered_qos_profiles: \"{_qos(topic)}\"\n"
            f"      message_count: {counts[topic]}\n" for topic, kind in TOPICS.items())
        total = sum(counts.values())
        (staging / "metadata.yaml").write_text(
            "rosbag2_bagfile_information:\n  version: 5\n  storage_identifier: mcap\n"
            f"  duration:\n    nanoseconds: {end - start}\n  starting_time:\n    nanoseconds_since_epoch: {start}\n"
            f"  message_count: {total}\n  topics_with_message_count:\n{topics}"
            "  compression_format: \"\"\n  compression_mode: \"\"\n"
            f"  relative_file_paths:\n    - {name}\n  files:\n    - path: {name}\n      starting_time:\n"
            f"        nanoseconds_since_epoch: {start}\n      duration:\n        nanoseconds: {end - start}\n"
            f"      message_count: {total}\n", encoding="utf-8")
        os.replace(staging, folder)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    return folder


def _qos(topic: str) -> str:
    """rosbag2's QoS text of a topic, escaped for a double-quoted YAML scalar ("" when default)."""
    if topic not in _LATCHED:
        return ""
    return _LATCHED_QOS.replace("\n", "\\n")


def _write(result: Any, path: str | Path) -> tuple[dict[str, int], tuple[int, int]]:
    """write_mcap(); returns the messages per topic and the first and last log times [ns]."""
    from . import urdf
    from .result import MODES

    path = output_file("path", path)
    _, store = _dependencies()
    types = store.types
    scenario = result.scenario
    model = urdf.robot_model(scenario)
    stamps = np.rint(np.asarray(result.time) * 1e9).astype(np.int64)
    n = len(stamps)

    def header(ns: int, frame: str) -> Any:
        return _header(types, ns, frame)

    Vector3, Quaternion = types["geometry_msgs/msg/Vector3"], types["geometry_msgs/msg/Quaternion"]
    Transform, TransformStamped = types["geometry_msgs/msg/Transform"], types["geometry_msgs/msg/TransformStamped"]

    def stamped(ns: int, parent: str, child: str, matrix: np.ndarray, q: np.ndarray) -> Any:
        t = matrix[:3, 3]
        return TransformStamped(header=header(ns, parent), child_frame_id=child,
                                transform=Transform(translation=Vector3(x=float(t[0]), y=float(t[1]), z=float(t[2])),
                                                    rotation=Quaternion(x=float(q[0]), y=float(q[1]), z=float(q[2]),
                                                                        w=float(q[3]))))

    pose, twist = np.asarray(result.pose), np.asarray(result.twist)
    servo, wheel_angle, wheel_speed = (np.asarray(result.joint_angle), np.asarray(result.wheel_angle),
                                       np.asarray(result.wheel_speed))
    positions = urdf.joint_positions(scenario, pose[:, [0, 1, 3]], wheel_angle, servo[:, :3],
                                     elbow=np.asarray(result.elbow)[:, 1])
    local = model.joint_transforms(positions)
    moving = [j for j in model.joints if j.name not in _BASE_JOINTS and j.kind != "fixed"]
    fixed = [j for j in model.joints if j.kind == "fixed"]
    rotations = {j.name: _quaternions(np.broadcast_to(local[j.name], (n, 4, 4))[:, :3, :3]) for j in moving}
    yaw = np.stack([np.zeros(n), np.zeros(n), np.sin(pose[:, 3] / 2), np.cos(pose[:, 3] / 2)], axis=1)
    # The commanded twist from the wheel references (eq. 4 with the scenario's geometry).
    r_right, r_left = scenario["drive.wheel_radius_right_m"], scenario["drive.wheel_radius_left_m"]
    reference = np.asarray(result.wheel_reference)
    rim = np.stack([r_right * reference[:, 0], r_left * reference[:, 1]], axis=1)
    command = np.stack([(rim[:, 0] + rim[:, 1]) / 2, (rim[:, 0] - rim[:, 1]) / (2 * scenario["drive.half_track_m"])],
                       axis=1)
    nan4 = [float("nan")] * 4

    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        log = McapLog(f, TOPICS)
        put, counts, span = log.put, log.counts, log.span
        start = int(stamps[0]) if n else 0
        put("/robot_description", start, types["std_msgs/msg/String"](data=model.to_urdf()))
        statics = [stamped(start, j.parent, j.child, np.asarray(local[j.name][0]),
                           _quaternions(np.asarray(local[j.name][:1, :3, :3]))[0]) for j in fixed]
        put("/tf_static", start, types["tf2_msgs/msg/TFMessage"](transforms=statics))
        pushes = sorted((float(t), float(dx), float(dy)) for t, dx, dy in scenario.get("pushes", []))
        last_mode = None
        JointState, Odometry = types["sensor_msgs/msg/JointState"], types["nav_msgs/msg/Odometry"]
        Pose, Point = types["geometry_msgs/msg/Pose"], types["geometry_msgs/msg/Point"]
        Twist = types["geometry_msgs/msg/Twist"]
        PoseWithCovariance = types["geometry_msgs/msg/PoseWithCovariance"]
        TwistWithCovariance = types["geometry_msgs/msg/TwistWithCovariance"]
        zeros36 = np.zeros(36)
        for k in range(n):
            ns = int(stamps[k])
            put("/joint_states", ns, JointState(
                header=header(ns, ""), name=list(JOINT_NAMES),
                position=np.array([*servo[k], *wheel_angle[k]], dtype=np.float64),
                velocity=np.array([*nan4, *wheel_speed[k]], dtype=np.float64), effort=np.zeros(0)))
            base = Pose(position=Point(x=float(pose[k, 0]), y=float(pose[k, 1]), z=0.0),
                        orientation=Quaternion(x=0.0, y=0.0, z=float(yaw[k, 2]), w=float(yaw[k, 3])))
            put("/odom", ns, Odometry(
                header=header(ns, "odom"), child_frame_id="base_link",
                pose=PoseWithCovariance(pose=base, covariance=zeros36),
                twist=TwistWithCovariance(twist=Twist(linear=Vector3(x=float(twist[k, 0]), y=0.0, z=0.0),
                                                      angular=Vector3(x=0.0, y=0.0, z=float(twist[k, 1]))),
                                          covariance=zeros36)))
            base_matrix = np.eye(4)
            base_matrix[:3, 3] = (pose[k, 0], pose[k, 1], 0.0)
            transforms = [stamped(ns, "odom", "base_link", base_matrix, yaw[k])]
            transforms += [stamped(ns, j.parent, j.child, np.asarray(local[j.name][k]), rotations[j.name][k])
                           for j in moving]
            put("/tf", ns, types["tf2_msgs/msg/TFMessage"](transforms=transforms))
            put("/cmd_vel", ns, Twist(linear=Vector3(x=float(command[k, 0]), y=0.0, z=0.0),
                                      angular=Vector3(x=0.0, y=0.0, z=float(command[k, 1]))))
            mode = int(result.mode[k])
            if mode != last_mode:
                put("/mode", ns, types["std_msgs/msg/String"](data=MODES[mode]))
                last_mode = mode
            while pushes and int(round(pushes[0][0] * 1e9)) <= ns:
                t, dx, dy = pushes.pop(0)
                push_ns = int(round(t * 1e9))
                put("/pushes", push_ns, types["geometry_msgs/msg/Vector3Stamped"](
                    header=header(push_ns, "odom"), vector=Vector3(x=dx, y=dy, z=0.0)))
        log.finish()
    return counts, (span[0] or 0, span[1] or 0)
