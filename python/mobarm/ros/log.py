# SPDX-License-Identifier: BSD-3-Clause
"""McapLog: an MCAP file written message by message, with the channels and schemas of the topics."""
from __future__ import annotations

from typing import Any

from .topics import _LATCHED, _LATCHED_QOS, _dependencies, _header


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
