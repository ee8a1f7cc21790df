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

# The package's parts: topics (the topics, frames, QoS and what the writers need installed), log
# (McapLog), records (a run's records as the messages take them), writer (a run as messages) and
# files (the MCAP and bag files).
from .files import stream_mcap, write_mcap, write_rosbag2
from .log import McapLog
from . import topics as _topics
from .topics import _dependencies, _quaternions  # noqa: F401 (the CLI and the tests use them)

#: Topic -> ROS 2 message type, in the order the file lists them.
TOPICS = _topics.TOPICS
#: The joint names of /joint_states, in the order of its arrays.
JOINT_NAMES = _topics.JOINT_NAMES

__all__ = ["TOPICS", "JOINT_NAMES", "McapLog", "write_mcap", "stream_mcap", "write_rosbag2"]

# The public names are documented, pickled and shown as the package's, wherever they are defined.
for _name in ("McapLog", "write_mcap", "stream_mcap", "write_rosbag2"):
    globals()[_name].__module__ = __name__
del _name
