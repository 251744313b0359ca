"""bag_replay: publish a bag's topics back onto the graph at recorded timing, or faster.

The serialized messages are published as they were recorded (rclpy
``publish(bytes)``), paced by their receive times divided by ``rate``. With
``clock: true`` the replay also publishes /clock from those receive times
(rosgraph_msgs/Clock, every ``1 / clock_rate`` of bag time), so nodes started
with use_sim_time run on the bag's time; a recorded /clock is then not
replayed (there would be two clocks).
"""
from __future__ import annotations

import time
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from collections.abc import Iterable, Iterator
from typing import TYPE_CHECKING

from panda_common.messages import set_stamp
from panda_common.node_runner import run_node
from panda_common.parameters import ParameterError, schema_for

if TYPE_CHECKING:
    import threading

    from rclpy.node import Node

SCHEMA = schema_for("bag_replay")
_DEFAULTS = SCHEMA.defaults()
CLOCK_HISTORY = 100  # /clock ticks the replay keeps for late-matching reliable subscribers
USAGE = SCHEMA.usage("""usage: bag_replay [--help] --ros-args -p bag:=DIR [-p rate:=2.0] [-p clock:=true]
                  [--params-file bags/config/bag_replay.yaml]

Publishes the topics of a rosbag2 bag (mcap or sqlite3; a killed recording is
repaired first) at their recorded timing divided by rate, optionally with
/clock from the bag for simulation time, then exits.
""")


@dataclass
class ReplayConfig:
    bag: str = _DEFAULTS["bag"]
    rate: float = _DEFAULTS["rate"]
    topics: tuple[str, ...] = tuple(_DEFAULTS["topics"])
    clock: bool = _DEFAULTS["clock"]
    clock_rate: float = _DEFAULTS["clock_rate"]
    wait_for_subscribers: float = _DEFAULTS["wait_for_subscribers"]

    def validate(self) -> ReplayConfig:
        errors = []
        try:
            SCHEMA.config({f.name: getattr(self, f.name) for f in fields(self)})
        except ParameterError as error:
            errors.append(str(error))
        if not self.bag:
            errors.append("bag (the bag directory) is required: -p bag:=DIR")
        elif not Path(self.bag).is_dir():
            errors.append(f"bag {self.bag} is not a directory")
        if errors:
            raise ValueError("; ".join(errors))
        return self


@dataclass(frozen=True)
class Scheduled:
    """One message of the replay: when (s after start, already divided by rate) and what."""
    at: float
    bag_ns: int
    topic: str
    data: bytes


def schedule(messages: Iterable[tuple[str, int, bytes]], rate: float) -> Iterator[Scheduled]:
    """(topic, bag ns, bytes) in receive order -> publication times relative to the first message.

    Lazy: a bag of camera images is streamed, never held in memory."""
    t0 = None
    for topic, ns, data in messages:
        t0 = ns if t0 is None else t0
        yield Scheduled((ns - t0) * 1e-9 / rate, ns, topic, bytes(data))


def main(args: list[str] | None = None) -> int:
    from bags.reader import BagError
    return run_node("bag_replay", USAGE, args, _make_node, config_errors=(ValueError, BagError), body=_replay)


def _make_node():
    """The replay node with its validated configuration as ``cfg``."""
    from rclpy.node import Node

    from bags.reader import BagReader

    node = Node("bag_replay")
    try:
        node.cfg = ReplayConfig(**asdict(SCHEMA.declare(node))).validate()
        BagReader(node.cfg.bag).close()  # repairs a killed recording, raises a clear BagError otherwise
    except BaseException:
        node.destroy_node()
        raise
    return node


def _replay(node: Node, stop: threading.Event) -> None:
    """Publish the bag once (or until ``stop``), then let reliable subscribers take the last messages."""
    from rosbags.rosbag2 import Reader

    from bags.ros_types import message_class, publisher_qos
    from panda_common import topics as graph_topics

    cfg = node.cfg
    log = node.get_logger()
    reader = Reader(cfg.bag)
    reader.open()
    try:
        wanted = [c for c in reader.connections
                  if ("*" in cfg.topics or c.topic in cfg.topics)
                  and not (cfg.clock and c.topic == graph_topics.CLOCK_TOPIC.name)]
        missing = [t for t in cfg.topics if t != "*" and t not in {c.topic for c in reader.connections}]
        if missing:
            log.warning(f"not in the bag, not replayed: {', '.join(missing)}")
        publishers = {}
        for c in wanted:
            if c.topic in publishers:
                continue
            try:
                cls = message_class(c.msgtype)
            except (ImportError, AttributeError) as exc:
                log.warning(f"{c.topic}: cannot load {c.msgtype} ({exc}); not replayed")
                continue
            publishers[c.topic] = node.create_publisher(
                cls, c.topic, publisher_qos(c.topic, list(getattr(c.ext, "offered_qos_profiles", []))))
        clock_pub = None
        if cfg.clock:
            from rosgraph_msgs.msg import Clock
            # Reliable with a history of ticks, not the topic's keep-last 1: a subscriber that matched the
            # replay a moment after the replay matched it gets the first ticks resent, not only the latest.
            clock_qos = graph_topics.qos_for(graph_topics.CLOCK_TOPIC)
            clock_qos.depth = CLOCK_HISTORY
            clock_pub = node.create_publisher(Clock, graph_topics.CLOCK_TOPIC.name, clock_qos)
            clock_msg = Clock()
        if cfg.wait_for_subscribers > 0:
            # /clock too: its first tick is the bag's start, which a subscriber matched later never sees.
            waited = [*publishers.values(), *([clock_pub] if clock_pub is not None else [])]
            deadline = time.monotonic() + cfg.wait_for_subscribers
            while time.monotonic() < deadline and not stop.is_set() and not all(
                    p.get_subscription_count() > 0 for p in waited):
                time.sleep(0.01)
        conns = [c for c in wanted if c.topic in publishers]
        plan = schedule(((c.topic, ns, data) for c, ns, data in reader.messages(connections=conns)), cfg.rate)
        total = sum(c.msgcount for c in conns)
        log.info(f"replaying {total} messages of {len(publishers)} topics from {cfg.bag} "
                 f"at {cfg.rate:g}x{' with /clock' if clock_pub else ''}")
        start = time.monotonic()
        next_clock_ns = None
        clock_step_ns = int(1e9 / cfg.clock_rate)
        sent = 0
        for item in plan:
            if stop.is_set():
                break
            delay = start + item.at - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            if clock_pub is not None and (next_clock_ns is None or item.bag_ns >= next_clock_ns):
                set_stamp(clock_msg.clock, item.bag_ns)
                clock_pub.publish(clock_msg)
                next_clock_ns = item.bag_ns + clock_step_ns
            publishers[item.topic].publish(item.data)
            sent += 1
        print(f"bag_replay: published {sent} of {total} messages", flush=True)
        # Let reliable subscribers take the last messages before the publishers go.
        time.sleep(0.5)
    finally:
        reader.close()
