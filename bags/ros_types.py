"""What the recorder and the replay need of ROS: message classes by name, QoS for a topic.

QoS: a known topic (panda_common.topics) gets the graph's profile, with a deep
queue for the recorder so that a burst is buffered instead of dropped; an
unknown topic gets what its publishers offer, best effort if any of them is
(a reliable subscription would not match a best-effort publisher), else
reliable; transient local only if every publisher is.
"""
from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

from panda_common import topics

if TYPE_CHECKING:
    from rclpy.duration import Duration
    from rclpy.qos import QoSProfile

KNOWN_TOPICS = {t.name: t for t in topics.ALL_TOPICS}
INFINITE_SEC, INFINITE_NSEC = 2147483647, 4294967295  # rmw's "infinite" duration, as rosbag2 writes it


def message_class(type_name: str) -> type:
    """``pkg/msg/Name`` -> the rosidl Python class (ImportError/AttributeError if not installed)."""
    parts = type_name.split("/")
    if len(parts) != 3 or parts[1] != "msg":
        raise ImportError(f"{type_name!r} is not a message type name (pkg/msg/Name)")
    module = importlib.import_module(f"{parts[0]}.msg")
    return getattr(module, parts[2])


def subscription_qos(topic: str, offered: list, depth: int) -> QoSProfile:
    """rclpy QoSProfile for recording ``topic`` given its publishers' offered QoS profiles."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    if topic in KNOWN_TOPICS:
        base = topics.qos_for(KNOWN_TOPICS[topic])
        reliability, durability = base.reliability, base.durability
    else:
        reliab = [p.reliability for p in offered]
        reliability = (ReliabilityPolicy.BEST_EFFORT
                       if not reliab or ReliabilityPolicy.BEST_EFFORT in reliab else ReliabilityPolicy.RELIABLE)
        durab = [p.durability for p in offered]
        durability = (DurabilityPolicy.TRANSIENT_LOCAL
                      if durab and all(d == DurabilityPolicy.TRANSIENT_LOCAL for d in durab)
                      else DurabilityPolicy.VOLATILE)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=reliability,
                      durability=durability)


def publisher_qos(topic: str, recorded: list[Qos]) -> QoSProfile:
    """rclpy QoSProfile for replaying ``topic``: the graph's, else the first one recorded."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    if topic in KNOWN_TOPICS:
        return topics.qos_for(KNOWN_TOPICS[topic])
    if recorded:
        q = recorded[0]
        rel = (ReliabilityPolicy.BEST_EFFORT if q.reliability == QosReliability.BEST_EFFORT
               else ReliabilityPolicy.RELIABLE)
        dur = (DurabilityPolicy.TRANSIENT_LOCAL if q.durability == QosDurability.TRANSIENT_LOCAL
               else DurabilityPolicy.VOLATILE)
        return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=max(1, q.depth or 10), reliability=rel,
                          durability=dur)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def _qos_time(duration: Duration) -> QosTime:
    ns = int(duration.nanoseconds)
    sec, nsec = divmod(ns, 10**9)
    if sec >= INFINITE_SEC:
        return QosTime(INFINITE_SEC, INFINITE_NSEC)
    return QosTime(sec, nsec)


def offered_qos(endpoint_qos: QoSProfile) -> Qos:
    """rclpy QoSProfile of a publisher -> the rosbags Qos written into the bag's metadata."""
    return Qos(history=QosHistory(int(endpoint_qos.history)), depth=int(endpoint_qos.depth),
               reliability=QosReliability(int(endpoint_qos.reliability)),
               durability=QosDurability(int(endpoint_qos.durability)),
               deadline=_qos_time(endpoint_qos.deadline), lifespan=_qos_time(endpoint_qos.lifespan),
               liveliness=QosLiveliness(int(endpoint_qos.liveliness)),
               liveliness_lease_duration=_qos_time(endpoint_qos.liveliness_lease_duration),
               avoid_ros_namespace_conventions=bool(endpoint_qos.avoid_ros_namespace_conventions))
