"""bag_recorder: record graph topics to a rosbag2 bag (mcap or sqlite3), surviving SIGKILL.

Subscriptions are ``raw=True``: rclpy hands over the serialized CDR bytes and
they go into the bag as they are (no deserialize/serialize on the 1 kHz path).
Receive times are the node clock's (wall time, or /clock with use_sim_time).
"""
from __future__ import annotations

import dataclasses
import time
from functools import partial
from typing import TYPE_CHECKING

from panda_common.node_runner import run_node
from panda_common.parameters import schema_for

if TYPE_CHECKING:
    from rosbags.interfaces import Connection

USAGE = schema_for("bag_recorder").usage("""usage: bag_recorder [--help] [--ros-args --params-file bags/config/bag_recorder.yaml] [-p output:=DIR]

Records topics of the graph into a rosbag2 bag directory through the shared
typestore (bags/typestore.py), with a metadata.yaml that `ros2 bag info` and
Foxglove read. SIGINT or SIGTERM finalize the bag; after a SIGKILL at most the
last flush_period is lost and bags.reader repairs the rest on first read
(or: python -m bags.recovery DIR). use_sim_time true: receive times from /clock.
""")


def main(args: list[str] | None = None) -> int:
    # The bag is finished (its metadata written) however the recorder ends.
    # A deep shared-memory port that the writers do not declare dead while the recorder is starved
    # (panda_common/config/fastdds_recorder.xml): it would otherwise lose every topic at once.
    return run_node("bag_recorder", USAGE, args, lambda: _node_class()(), config_errors=(ValueError, OSError),
                    on_exit=lambda node: node.finish(), transports="recorder")


def _node_class():
    from rclpy.node import Node

    from bags.durable_writer import DurableWriter
    from bags.recorder_config import SCHEMA, RecorderConfig
    from bags.ros_types import KNOWN_TOPICS, message_class, offered_qos, subscription_qos
    from bags.typestore import typestore
    from panda_common import topics

    class Recorder(Node):
        def __init__(self) -> None:
            super().__init__("bag_recorder")
            self.cfg = self._read_parameters().validate()
            self.store = typestore()
            self.writer = DurableWriter(self.cfg.output, self.cfg.storage, self.cfg.flush_period)
            self.use_sim_time = bool(self.get_parameter("use_sim_time").value)
            self.subscriptions_by_topic: dict = {}
            self._warned: set[str] = set()
            self.create_timer(self.cfg.flush_period, self.writer.flush)
            self.create_timer(self.cfg.discovery_period, self._discover)
            self._discover()
            what = "every topic" if self.cfg.all_topics else ", ".join(self.cfg.topics)
            self.get_logger().info(f"recording {what} to {self.cfg.output} ({self.cfg.storage})")

        def _read_parameters(self) -> RecorderConfig:
            return RecorderConfig(**dataclasses.asdict(SCHEMA.declare(self)))

        def _warn_once(self, key: str, text: str) -> None:
            if key not in self._warned:
                self._warned.add(key)
                self.get_logger().warning(text)

        def _discover(self) -> None:
            seen = dict(self.get_topic_names_and_types())
            wanted = set(seen) if self.cfg.all_topics else set(self.cfg.topics)
            for topic in sorted(wanted - set(self.subscriptions_by_topic)):
                types = seen.get(topic, [])
                if not types and topic in KNOWN_TOPICS:
                    # The graph's own topics: subscribed at once, so the first messages are not missed.
                    types = [KNOWN_TOPICS[topic].type]
                if not types:
                    self._warn_once(f"wait:{topic}", f"{topic}: no publisher yet; subscribing once one appears")
                    continue
                if len(types) > 1:
                    self._warn_once(f"types:{topic}", f"{topic} is published with several types {types}; "
                                    f"recording {types[0]}")
                self._subscribe(topic, types[0])

        def _subscribe(self, topic: str, type_name: str) -> None:
            if type_name not in self.store.fielddefs:
                self._warn_once(f"type:{topic}", f"{topic}: type {type_name} is not in the shared typestore; "
                                f"not recorded")
                return
            try:
                cls = message_class(type_name)
            except (ImportError, AttributeError) as exc:
                self._warn_once(f"import:{topic}", f"{topic}: cannot load {type_name} ({exc}); not recorded")
                return
            publishers = [p.qos_profile for p in self.get_publishers_info_by_topic(topic)]
            if not publishers and topic in KNOWN_TOPICS:
                publishers = [topics.qos_for(KNOWN_TOPICS[topic])]
            connection = self.writer.add_connection(topic, type_name, [offered_qos(p) for p in publishers])
            qos = subscription_qos(topic, publishers, self.cfg.queue_depth)
            self.subscriptions_by_topic[topic] = self.create_subscription(
                cls, topic, partial(self._on_message, connection), qos, raw=True)
            self.get_logger().info(f"recording {topic} ({type_name}, {qos.reliability.name.lower()})")

        def _on_message(self, connection: Connection, data: bytes) -> None:
            stamp = self.get_clock().now().nanoseconds if self.use_sim_time else time.time_ns()
            self.writer.write(connection, stamp, data)

        def finish(self) -> None:
            for sub in self.subscriptions_by_topic.values():
                self.destroy_subscription(sub)
            self.subscriptions_by_topic.clear()
            self.writer.close()
            counts = self.writer.message_counts()
            total = sum(counts.values())
            detail = ", ".join(f"{t}: {n}" for t, n in sorted(counts.items()))
            # stdout as well: the log may be gone once the context is shut down.
            print(f"bag_recorder: closed {self.cfg.output} with {total} messages ({detail})", flush=True)

    return Recorder
