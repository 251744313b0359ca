"""Every topic, service and QoS of the graph, in one place.

Names are absolute so that a node's namespace never changes them; the sim
bridge's evaluation-only ground truth lives under ``/sim/ground_truth`` so the
policy cannot read it by accident. QoS profiles are built lazily because the
ROS-free cores import this module too.
"""
from __future__ import annotations

import dataclasses
import re
from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from rclpy.qos import QoSProfile

# Sensor streams: best effort, keep last 5 (rclpy's qos_profile_sensor_data).
SENSOR = "sensor"
# Commands and states the control loop acts on: reliable, keep last 1, volatile.
COMMAND = "command"
# Low-rate status and events: reliable, keep last 10.
STATUS = "status"
# Latched facts (camera info): reliable, transient local, keep last 1.
LATCHED = "latched"
# /clock: best effort keep last 1 would lose ticks; rosgraph uses reliable.
CLOCK = "clock"


@dataclass(frozen=True)
class Topic:
    name: str
    type: str  # ROS type name, e.g. "sensor_msgs/msg/JointState"
    qos: str
    description: str


JOINT_STATES = Topic("/joint_states", "sensor_msgs/msg/JointState", SENSOR,
                     "Panda joint position, velocity, measured effort; every physics step")
TORQUE_COMMAND = Topic("/panda/torque_command", "msg_defs/msg/JointTorqueCommand", COMMAND,
                       "joint torques without gravity, from the controller at 1 kHz")
CAMERA_IMAGE = Topic("/camera/image_raw", "sensor_msgs/msg/Image", SENSOR,
                     "rgb8 image of the fixed scene camera")
CAMERA_INFO = Topic("/camera/camera_info", "sensor_msgs/msg/CameraInfo", SENSOR,
                    "intrinsics of the scene camera, with every image")
CLOCK_TOPIC = Topic("/clock", "rosgraph_msgs/msg/Clock", CLOCK, "simulation time")
BRIDGE_STATUS = Topic("/sim/status", "msg_defs/msg/BridgeStatus", STATUS,
                      "sim bridge counters at 10 Hz")
EPISODE_EVENTS = Topic("/sim/events", "msg_defs/msg/EpisodeEvent", STATUS,
                       "resets, watchdog braking, rejected commands, joint-limit hits, obstacle contacts")
GT_EE_POSE = Topic("/sim/ground_truth/ee_pose", "geometry_msgs/msg/PoseStamped", SENSOR,
                   "evaluation only: TCP pose in the world frame")
GT_OBJECT_POSE = Topic("/sim/ground_truth/object_pose", "geometry_msgs/msg/PoseStamped", SENSOR,
                       "evaluation only: box pose in the world frame")
GOAL = Topic("/goal", "geometry_msgs/msg/PointStamped", STATUS,
             "task goal in the world frame (TCP goal for reach, box goal for push)")
POLICY_ACTION = Topic("/policy/action", "msg_defs/msg/PolicyAction", COMMAND,
                      "normalized policy action at 60 Hz")
CONTROLLER_STATE = Topic("/controller/state", "msg_defs/msg/ControllerState", STATUS,
                         "targets, tracking error, ECV/NTE and loop timing")
TRACKED_OBJECT = Topic("/tracker/object", "msg_defs/msg/TrackedObject", SENSOR,
                       "THOR box, score, memory statistics")
OBJECT_POSITION = Topic("/tracker/object_position", "geometry_msgs/msg/PointStamped", SENSOR,
                        "tracked box centre on the table plane, world frame")
LATENT_STATE = Topic("/perception/latent", "msg_defs/msg/LatentState", SENSOR,
                     "beta-VAE latent of each camera image")
FRANKA_STATUS = Topic("/franka/status", "diagnostic_msgs/msg/DiagnosticStatus", STATUS,
                      "franka_bridge: bridge state, robot mode, libfranka's command success rate, last error")

# The multi-arm lifting graph (sim_bridge.lift_node, clas.agent_node): o_c of CLAS, the pot's pose, for
# every agent; its ground truth for evaluation. Each arm's own topics are the single-arm ones under its
# namespace (:func:`in_namespace`).
POT_POSE = Topic("/pot/pose", "geometry_msgs/msg/PoseStamped", SENSOR,
                 "lifting scenes: pot pose (bottom-face centre) in the world frame, the agents' shared o_c")
GT_POT_POSE = Topic("/sim/ground_truth/pot_pose", "geometry_msgs/msg/PoseStamped", SENSOR,
                    "evaluation only, lifting scenes: pot pose in the world frame")
# The topics every arm of a multi-arm graph has under its namespace.
ARM_TOPICS: tuple[Topic, ...] = (JOINT_STATES, TORQUE_COMMAND, POLICY_ACTION, CONTROLLER_STATE)

ALL_TOPICS: tuple[Topic, ...] = (
    JOINT_STATES, TORQUE_COMMAND, CAMERA_IMAGE, CAMERA_INFO, CLOCK_TOPIC, BRIDGE_STATUS,
    EPISODE_EVENTS, GT_EE_POSE, GT_OBJECT_POSE, GOAL, POLICY_ACTION, CONTROLLER_STATE,
    TRACKED_OBJECT, OBJECT_POSITION, LATENT_STATE, FRANKA_STATUS, POT_POSE, GT_POT_POSE,
)

_NAMESPACE = re.compile(r"[A-Za-z][A-Za-z0-9_]*")


def arm_namespace(index: int) -> str:
    """The namespace of arm ``index`` of a multi-arm graph: ``arm_<index>``."""
    if not (isinstance(index, int) and index >= 0):
        raise ValueError(f"an arm index is an integer >= 0, got {index!r}")
    return f"arm_{index}"


def in_namespace(topic: Topic, namespace: str) -> Topic:
    """``topic`` under ``namespace`` (``arm_0`` or ``/arm_0``: ``/arm_0/joint_states``); "" leaves it as it is.

    Names stay absolute: the namespace is put into the name here, once, not by ROS's node namespace,
    so a node's own namespace (or a remapping) still never changes what it talks to."""
    ns = namespace.strip("/")
    if not ns:
        return topic
    if not all(_NAMESPACE.fullmatch(part) for part in ns.split("/")):
        raise ValueError(f"namespace {namespace!r}: each part must be a letter followed by letters, digits "
                         f"or underscores")
    return dataclasses.replace(topic, name=f"/{ns}{topic.name}")


RESET_SERVICE = "/sim/reset"  # msg_defs/srv/ResetEpisode
# franka_bridge: libfranka's automatic error recovery (std_srvs/srv/Trigger); never called by the graph.
RECOVER_SERVICE = "/franka/recover_from_errors"

WORLD_FRAME = "world"
CAMERA_FRAME = "scene_camera_optical"


def qos_profile(kind: str) -> QoSProfile:
    """The rclpy QoS profile for one of the kinds above."""
    from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy,
                           qos_profile_sensor_data)
    if kind == SENSOR:
        return qos_profile_sensor_data
    if kind == COMMAND:
        return QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST,
                          reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)
    if kind == STATUS:
        return QoSProfile(depth=10, history=HistoryPolicy.KEEP_LAST,
                          reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)
    if kind == LATCHED:
        return QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST,
                          reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.TRANSIENT_LOCAL)
    if kind == CLOCK:
        return QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST,
                          reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)
    raise ValueError(f"unknown QoS kind {kind!r}")


def qos_for(topic: Topic, depth: int | None = None) -> QoSProfile:
    """The topic's QoS profile; ``depth``: a subscriber's own keep-last history instead of the kind's (the
    reliability and durability, which decide matching, stay the topic's)."""
    qos = qos_profile(topic.qos)
    if depth is None:
        return qos
    from rclpy.qos import QoSProfile
    return QoSProfile(history=qos.history, depth=int(depth), reliability=qos.reliability,
                      durability=qos.durability)
