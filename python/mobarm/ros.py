# SPDX-License-Identifier: BSD-3-Clause
"""A run as a robotics log: an MCAP file with ROS 2 messages (CDR, with their schemas), which
Foxglove, rerun, PlotJuggler and ``ros2 bag`` open without a ROS installation.

Topics (REP 103 axes and units, REP 105 frames: ``odom`` fixed in the world, ``base_link`` at the
middle of the wheel axle), every message stamped with the simulated time of its record:

============================  ============================  =========================================================
topic                         type                          content
============================  ============================  =========================================================
``/joint_states``             sensor_msgs/JointState        servo and wheel angles; wheel speeds (servos: NaN)
``/odom``                     nav_msgs/Odometry             the base pose and twist (odom -> base_link)
``/tf``                       tf2_msgs/TFMessage            odom -> base_link, the URDF's moving joints
``/tf_static``                tf2_msgs/TFMessage            the URDF's fixed joints, once
``/cmd_vel``                  geometry_msgs/Twist           the twist the wheel references command (eq. 4)
``/arm_controller/commands``  std_msgs/Float64MultiArray    the joint setpoints theta1, theta2, theta3, gripper [rad]
``/mode``                     std_msgs/String               the supervisor's mode, at each change
``/pushes``                   geometry_msgs/Vector3Stamped  each push (dx, dy) in odom, at its time
``/robot_description``        std_msgs/String               the URDF (mobarm.urdf), once, latched
============================  ============================  =========================================================

The messages are serialised by rosbags' CDR serialiser (those of a fixed layout through a
template it made, numpy filling in the numbers) into an ``mcap`` container; the tests read them
back with mcap-ros2-support's own CDR decoder (an independent implementation).
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ._files import atomic_path, output_file

__all__ = ["TOPICS", "JOINT_NAMES", "McapLog", "write_mcap", "stream_mcap", "write_rosbag2"]

#: Topic -> ROS 2 message type, in the order the file lists them.
TOPICS = {
    "/robot_description": "std_msgs/msg/String",
    "/tf_static": "tf2_msgs/msg/TFMessage",
    "/joint_states": "sensor_msgs/msg/JointState",
    "/odom": "nav_msgs/msg/Odometry",
    "/tf": "tf2_msgs/msg/TFMessage",
    "/cmd_vel": "geometry_msgs/msg/Twist",
    "/arm_controller/commands": "std_msgs/msg/Float64MultiArray",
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
        """Writes `message` (a rosbags message of the topic's type) on `topic` at `ns` [ns]."""
        data = self.store.serialize_cdr(message, self.topics[topic])
        self.writer.add_message(channel_id=self.channels[topic], log_time=ns, publish_time=ns, data=bytes(data))
        self.counts[topic] += 1
        self.span[0] = ns if self.span[0] is None else min(self.span[0], ns)
        self.span[1] = ns if self.span[1] is None else max(self.span[1], ns)

    def header(self, ns: int, frame: str = "") -> Any:
        """A std_msgs/Header at `ns` in `frame`."""
        return _header(self.store.types, ns, frame)

    def finish(self) -> None:
        """Writes the summary and the footer: the file is complete."""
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


def stream_mcap(scenario: Any, path: str | Path, *, duration_s: float | None = None, decimation: int = 1,
                progress: Any = None, cancel: Any = None) -> Path:
    """Runs `scenario` (a preset, a file or a dict) and writes it as write_mcap() does while it
    runs, CHUNK_RECORDS records at a time: memory bounded whatever the length (a 10^7-tick run at
    every tick peaks below 300 MB, bench_python), the file whole or not at all.  `progress(text)`
    hears of each chunk; Ctrl-C (KeyboardInterrupt) or setting `cancel` (mobarm.Cancelled) stops
    it within about 10 ms of simulation, leaving nothing.  Returns the path."""
    import time as _time

    from . import _core
    from ._checks import ticks, whole
    from .scenario import load_scenario

    path = output_file("path", path)
    _dependencies()
    sc = _core.validate_scenario(scenario) if isinstance(scenario, dict) else load_scenario(scenario)
    dt = sc["dt"]
    decimation = whole("decimation", decimation, 1, 2**62)
    total = ticks("duration_s", sc["duration_s"] if duration_s is None else duration_s, dt, max_ticks=2**62)
    robot = _core.MobileManipulator(sc)
    # Whole multiples of the decimation: the chunks' records are the whole run's.
    chunk_ticks = max(1, CHUNK_RECORDS // decimation) * decimation if decimation <= CHUNK_RECORDS else decimation
    start = _time.perf_counter()
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        log = McapLog(f, TOPICS)
        writer = _RunWriter(sc, log)
        done = 0
        while done < total:
            n = min(chunk_ticks, total - done)
            if cancel is not None and cancel.is_set():  # between chunks too: a chunk may be shorter than a check
                raise _core.Cancelled(f"stream_mcap: cancelled after {done} of {total} ticks")
            before = robot.tick
            part = robot.run(duration_s=n * dt, decimation=decimation, cancel=cancel)
            if robot.tick - before != n:  # the core's rounding of n * dt is n: a guard, not a path
                raise RuntimeError(f"stream_mcap: ran {robot.tick - before} ticks for {n}")
            writer.records(_Records.of(part))
            del part
            done += n
            if progress is not None:
                rate = done / max(_time.perf_counter() - start, 1e-9)
                progress(f"{done:,} of {total:,} ticks ({100 * done / total:.1f} %), {rate:,.0f} ticks/s, "
                         f"{sum(log.counts.values()):,} messages")
        log.finish()
    return path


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
    path = output_file("path", path)
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        log = McapLog(f, TOPICS)
        writer = _RunWriter(result.scenario, log)
        n = len(result.time)
        for lo in range(0, max(n, 1), CHUNK_RECORDS):
            writer.records(_Records.of(result, slice(lo, lo + CHUNK_RECORDS)))
        log.finish()
    return log.counts, (log.span[0] or 0, log.span[1] or 0)


#: Records encoded at a time: bounded memory (about 50 MB of messages) whatever the run's length.
CHUNK_RECORDS = 1 << 15
# The signals a run's messages are made of.
_RECORD_SIGNALS = ("time", "pose", "twist", "joint_angle", "wheel_angle", "wheel_speed", "elbow", "wheel_reference",
                   "joint_reference", "mode")


class _Records:
    """A run's signals for some of its records, as arrays."""

    def __init__(self, arrays: dict[str, np.ndarray]) -> None:
        self.__dict__.update(arrays)

    @classmethod
    def of(cls, result: Any, rows: slice = slice(None)) -> "_Records":
        return cls({name: np.asarray(getattr(result, name))[rows] for name in _RECORD_SIGNALS})


class _Template:
    """The CDR bytes of a message type whose layout is the same for every message (fixed names,
    array sizes and frame ids): one message serialised by rosbags with a distinct sentinel in each
    numeric slot, each slot's offset found from its sentinel; then N messages are N copies with
    their numbers written into the slots by numpy, bit for bit what rosbags would write."""

    def __init__(self, store: Any, kind: str, build) -> None:
        import struct

        self.slots: dict[str, tuple[int, str]] = {}
        patterns: dict[str, tuple[bytes, str]] = {}

        def slot(name: str, dtype: str = "<f8") -> Any:
            i = len(patterns) + 1
            if dtype == "<f8":  # a finite double no run produces: exponent 0x7e5, the index in the mantissa
                bits = struct.pack("<Q", 0x7E5A_0000_0000_0000 | (i << 20) | 0xA5C3)
                patterns[name] = (bits, dtype)
                return struct.unpack("<d", bits)[0]
            value = (0x5A00_0000 if dtype == "<i4" else 0x3A00_0000) + 0x0101 * i  # sec, nanosec (< 1e9)
            patterns[name] = (struct.pack({"<i4": "<i", "<u4": "<I"}[dtype], value), dtype)
            return value

        message = build(slot)
        self.kind = kind
        self.bytes = np.frombuffer(bytes(store.serialize_cdr(message, kind)), dtype=np.uint8)
        raw = self.bytes.tobytes()
        for name, (bits, dtype) in patterns.items():
            at = raw.find(bits)
            if at < 0 or raw.find(bits, at + 1) >= 0:
                raise AssertionError(f"{kind}: slot {name} not found once in its CDR template")
            self.slots[name] = (at, dtype)

    def encode(self, values: dict[str, np.ndarray], n: int) -> np.ndarray:
        """(n, size) bytes: message k with slot s = values[s][k]."""
        out = np.tile(self.bytes, (n, 1))
        for name, (at, dtype) in self.slots.items():
            column = np.ascontiguousarray(np.broadcast_to(values[name], (n,)), dtype=dtype)
            out[:, at:at + column.itemsize] = column.view(np.uint8).reshape(n, column.itemsize)
        return out


class _RunWriter:
    """A run's messages (see the module's header) written into `log` as its records come, in
    time order, a chunk of records at a time: write_mcap() with a whole run, stream_mcap() while
    the run goes."""

    def __init__(self, scenario: dict[str, Any], log: McapLog) -> None:
        from . import urdf

        self.scenario, self.log = scenario, log
        self.store = store = log.store
        types = store.types
        self.model = model = urdf.robot_model(scenario)
        self.moving = [j for j in model.joints if j.name not in _BASE_JOINTS and j.kind != "fixed"]
        self.fixed = [j for j in model.joints if j.kind == "fixed"]
        self.pushes = sorted((float(t), float(dx), float(dy)) for t, dx, dy in scenario.get("pushes", []))
        self.last_mode: int | None = None
        self.started = False
        T = types
        V3, Q = T["geometry_msgs/msg/Vector3"], T["geometry_msgs/msg/Quaternion"]

        def header(slot: Any, frame: str, prefix: str = "") -> Any:
            return T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](
                sec=slot(prefix + "sec", "<i4"), nanosec=slot(prefix + "nanosec", "<u4")), frame_id=frame)

        def twist(slot: Any) -> Any:
            return T["geometry_msgs/msg/Twist"](linear=V3(x=slot("v"), y=0.0, z=0.0),
                                                angular=V3(x=0.0, y=0.0, z=slot("omega")))

        def transform(slot: Any, i: int, parent: str, child: str) -> Any:
            p = f"{i}."
            return T["geometry_msgs/msg/TransformStamped"](
                header=header(slot, parent, p), child_frame_id=child,
                transform=T["geometry_msgs/msg/Transform"](
                    translation=V3(x=slot(p + "tx"), y=slot(p + "ty"), z=slot(p + "tz")),
                    rotation=Q(x=slot(p + "qx"), y=slot(p + "qy"), z=slot(p + "qz"), w=slot(p + "qw"))))

        nan4 = [float("nan")] * 4
        self.templates = {
            "/joint_states": _Template(store, TOPICS["/joint_states"], lambda slot: T["sensor_msgs/msg/JointState"](
                header=header(slot, ""), name=list(JOINT_NAMES),
                position=np.array([slot(f"p{i}") for i in range(6)]),
                velocity=np.array([*nan4, slot("p6"), slot("p7")]), effort=np.zeros(0))),
            "/odom": _Template(store, TOPICS["/odom"], lambda slot: T["nav_msgs/msg/Odometry"](
                header=header(slot, "odom"), child_frame_id="base_link",
                pose=T["geometry_msgs/msg/PoseWithCovariance"](
                    pose=T["geometry_msgs/msg/Pose"](position=T["geometry_msgs/msg/Point"](x=slot("x"), y=slot("y"), z=0.0),
                                                     orientation=Q(x=0.0, y=0.0, z=slot("qz"), w=slot("qw"))),
                    covariance=np.zeros(36)),
                twist=T["geometry_msgs/msg/TwistWithCovariance"](twist=twist(slot), covariance=np.zeros(36)))),
            "/tf": _Template(store, TOPICS["/tf"], lambda slot: T["tf2_msgs/msg/TFMessage"](
                transforms=[transform(slot, 0, "odom", "base_link")]
                + [transform(slot, i + 1, j.parent, j.child) for i, j in enumerate(self.moving)])),
            "/cmd_vel": _Template(store, TOPICS["/cmd_vel"], twist),
            "/arm_controller/commands": _Template(store, TOPICS["/arm_controller/commands"], lambda slot: T[
                "std_msgs/msg/Float64MultiArray"](
                layout=T["std_msgs/msg/MultiArrayLayout"](
                    dim=[T["std_msgs/msg/MultiArrayDimension"](label="joints", size=4, stride=4)], data_offset=0),
                data=np.array([slot(f"a{i}") for i in range(4)]))),
        }

    def _start(self, ns: int, local: dict[str, np.ndarray]) -> None:
        """The latched topics, once: the URDF and the fixed joints' transforms."""
        types = self.store.types
        self.log.put("/robot_description", ns, types["std_msgs/msg/String"](data=self.model.to_urdf()))
        statics = []
        for j in self.fixed:
            m = np.asarray(local[j.name][0])
            q = _quaternions(m[None, :3, :3])[0]
            t = m[:3, 3]
            statics.append(types["geometry_msgs/msg/TransformStamped"](
                header=_header(types, ns, j.parent), child_frame_id=j.child,
                transform=types["geometry_msgs/msg/Transform"](
                    translation=types["geometry_msgs/msg/Vector3"](x=float(t[0]), y=float(t[1]), z=float(t[2])),
                    rotation=types["geometry_msgs/msg/Quaternion"](x=float(q[0]), y=float(q[1]), z=float(q[2]),
                                                                   w=float(q[3])))))
        self.log.put("/tf_static", ns, types["tf2_msgs/msg/TFMessage"](transforms=statics))
        self.started = True

    def records(self, r: _Records) -> None:
        """Writes the messages of records `r` (after those written before)."""
        from . import urdf
        from .result import MODES

        types = self.store.types
        stamps = np.rint(np.asarray(r.time, dtype=float) * 1e9).astype(np.int64)
        n = len(stamps)
        sc = self.scenario
        if n == 0:
            if not self.started:
                self._start(0, self.model.joint_transforms(urdf.joint_positions(sc)))
            return
        sec, nanosec = stamps // 1_000_000_000, stamps % 1_000_000_000
        pose = r.pose
        positions = urdf.joint_positions(sc, pose[:, [0, 1, 3]], r.wheel_angle, r.joint_angle[:, :3],
                                         elbow=r.elbow[:, 1])
        local = self.model.joint_transforms(positions)
        if not self.started:
            self._start(int(stamps[0]), local)
        half_yaw = pose[:, 3] / 2
        qz, qw = np.sin(half_yaw), np.cos(half_yaw)
        # The commanded twist from the wheel references (eq. 4 with the scenario's geometry).
        rim_right = sc["drive.wheel_radius_right_m"] * r.wheel_reference[:, 0]
        rim_left = sc["drive.wheel_radius_left_m"] * r.wheel_reference[:, 1]
        stamp = {"sec": sec, "nanosec": nanosec}
        tf = {"0.sec": sec, "0.nanosec": nanosec, "0.tx": pose[:, 0], "0.ty": pose[:, 1], "0.tz": 0.0,
              "0.qx": 0.0, "0.qy": 0.0, "0.qz": qz, "0.qw": qw}
        for i, j in enumerate(self.moving):
            m = np.broadcast_to(local[j.name], (n, 4, 4))
            q = _quaternions(m[:, :3, :3])
            p = f"{i + 1}."
            tf.update({p + "sec": sec, p + "nanosec": nanosec, p + "tx": m[:, 0, 3], p + "ty": m[:, 1, 3],
                       p + "tz": m[:, 2, 3], p + "qx": q[:, 0], p + "qy": q[:, 1], p + "qz": q[:, 2], p + "qw": q[:, 3]})
        values = {
            "/joint_states": {**stamp, **{f"p{i}": r.joint_angle[:, i] for i in range(4)},
                              "p4": r.wheel_angle[:, 0], "p5": r.wheel_angle[:, 1], "p6": r.wheel_speed[:, 0],
                              "p7": r.wheel_speed[:, 1]},
            "/odom": {**stamp, "x": pose[:, 0], "y": pose[:, 1], "qz": qz, "qw": qw, "v": r.twist[:, 0],
                      "omega": r.twist[:, 1]},
            "/tf": tf,
            "/cmd_vel": {"v": (rim_right + rim_left) / 2,
                         "omega": (rim_right - rim_left) / (2 * sc["drive.half_track_m"])},
            "/arm_controller/commands": {f"a{i}": r.joint_reference[:, i] for i in range(4)},
        }
        encoded = [(topic, self.templates[topic].encode(v, n)) for topic, v in values.items()]
        put, add, channels, counts = self.log.put, self.log.writer.add_message, self.log.channels, self.log.counts
        ids = [(topic, channels[topic], rows) for topic, rows in encoded]
        modes = np.asarray(r.mode)
        for k in range(n):
            ns = int(stamps[k])
            for topic, channel, rows in ids:
                add(channel_id=channel, log_time=ns, publish_time=ns, data=rows[k].tobytes())
            mode = int(modes[k])
            if mode != self.last_mode:
                put("/mode", ns, types["std_msgs/msg/String"](data=MODES[mode]))
                self.last_mode = mode
            while self.pushes and int(round(self.pushes[0][0] * 1e9)) <= ns:
                t, dx, dy = self.pushes.pop(0)
                push_ns = int(round(t * 1e9))
                put("/pushes", push_ns, types["geometry_msgs/msg/Vector3Stamped"](
                    header=_header(types, push_ns, "odom"), vector=types["geometry_msgs/msg/Vector3"](x=dx, y=dy, z=0.0)))
        for topic, _, _ in ids:
            counts[topic] += n
        first, last = int(stamps[0]), int(stamps[-1])
        self.log.span[0] = first if self.log.span[0] is None else min(self.log.span[0], first)
        self.log.span[1] = last if self.log.span[1] is None else max(self.log.span[1], last)
