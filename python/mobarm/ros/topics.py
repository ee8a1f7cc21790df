# SPDX-License-Identifier: BSD-3-Clause
"""The topics a run is logged on, their frames and quality of service, and what the writers need installed."""
from __future__ import annotations

from typing import Any

import numpy as np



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


def _qos(topic: str) -> str:
    """rosbag2's QoS text of a topic, escaped for a double-quoted YAML scalar ("" when default)."""
    if topic not in _LATCHED:
        return ""
    return _LATCHED_QOS.replace("\n", "\\n")
