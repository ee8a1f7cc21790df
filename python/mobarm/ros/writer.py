# SPDX-License-Identifier: BSD-3-Clause
"""One run written as messages on the topics, chunk by chunk, into a writer."""
from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from .._files import atomic_path, output_file
from .topics import JOINT_NAMES, TOPICS, _BASE_JOINTS, _header, _quaternions
from .log import McapLog
from . import records
from .records import _Records, _Template


def _write(result: Any, path: str | Path) -> tuple[dict[str, int], tuple[int, int]]:
    """write_mcap(); returns the messages per topic and the first and last log times [ns]."""
    path = output_file("path", path)
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        log = McapLog(f, TOPICS)
        writer = _RunWriter(result.scenario, log)
        n = len(result.time)
        for lo in range(0, max(n, 1), records.CHUNK_RECORDS):
            writer.records(_Records.of(result, slice(lo, lo + records.CHUNK_RECORDS)))
        log.finish()
    return log.counts, (log.span[0] or 0, log.span[1] or 0)


class _RunWriter:
    """A run's messages (see the module's header) written into `log` as its records come, in
    time order, a chunk of records at a time: write_mcap() with a whole run, stream_mcap() while
    the run goes."""

    def __init__(self, scenario: dict[str, Any], log: McapLog) -> None:
        from .. import urdf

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
        from .. import urdf
        from ..result import MODES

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
