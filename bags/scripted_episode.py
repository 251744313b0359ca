"""Record a real in-process closed loop into a bag, in the graph's topics and types.

Until the full graph records its own bags, this makes the datasets the
offline metrics are tested on: the sim-bridge core (``gap`` profile by
default, the stand-in for the real robot) + the controller library + a
scripted, seeded action sequence at the policy rate, through
:func:`bags.control_loop.run_actions`. Every message is what the graph's
nodes publish (sim_bridge: /joint_states every tick, /sim/ground_truth/* at
100 Hz, /goal, /sim/status, /sim/events reset; controller: /controller/state
and /panda/torque_command every tick; policy: /policy/action), serialized
through the shared typestore. The recorder's receive time is the header stamp
plus a fixed 0.2 ms.

:class:`OnlineMetrics` returns what the controller library computed online
during the run (its episode ECV/NTE, the final ground-truth distance), for
comparison with what :mod:`bags.metrics` computes from the bag.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np

from bags.control_loop import Tick, run_actions
from bags.durable_writer import DurableWriter
from bags.typestore import typestore
from controller_node.spaces import action_dim, make_controller
from panda_common import panda_limits, topics
from sim_bridge.bridge_core import BridgeCore

if TYPE_CHECKING:
    from rosbags.typesys.store import Typestore

RECEIVE_DELAY_NS = 200_000
BAG_EPOCH_NS = 1_700_000_000 * 10**9  # receive times start here (a wall-clock-like origin)
GROUND_TRUTH_EVERY = 10  # ticks (100 Hz)


@dataclass(frozen=True)
class OnlineMetrics:
    ecv: float
    nte: float
    policy_steps: int
    acc_cm: float  # final distance to the goal (TCP for reach, box for push)


def sinusoid_with_noise(dim: int, seed: int, amplitude: float = 0.3, noise: float = 0.08,
                        frequency: float = 0.5) -> Callable[[int, float], np.ndarray]:
    """A smooth sweep plus seeded noise, so that some steps violate the Panda's rate limits."""
    rng = np.random.default_rng(seed)
    phase = rng.uniform(0, 2 * np.pi, dim)

    def action(i: int, t: float) -> np.ndarray:
        return np.clip(amplitude * np.sin(2 * np.pi * frequency * t + phase)
                       + noise * rng.uniform(-1, 1, dim), -1, 1)
    return action


def _time(store: Typestore, ns: int):
    sec, nanosec = divmod(int(ns), 10**9)
    return store.types["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec)


def record_scripted_episode(path: Path | str, action_space: str = "JV", profile: str = "gap",
                            task: str = "reach", seed: int = 0, duration: float = 2.0,
                            policy_dt: float = 1 / 60, safety: bool = True, storage: str = "mcap",
                            script: Callable[[int, float], np.ndarray] | None = None,
                            skip_topics: tuple[str, ...] = (), joint_states_until: float | None = None,
                            claimed_space_in_messages: str | None = None) -> OnlineMetrics:
    """Run one episode and write it to a new bag at ``path``.

    ``skip_topics``, ``joint_states_until`` and ``claimed_space_in_messages``
    make deliberately broken bags for the error tests.
    """
    store = typestore()
    T = store.types
    n_ticks = int(round(duration * 1000))
    n_steps = int(np.floor(duration / policy_dt - 1e-9)) + 1
    action_t = np.arange(n_steps) * policy_dt
    script = script or sinusoid_with_noise(action_dim(action_space), seed)
    action_data = np.array([script(i, t) for i, t in enumerate(action_t)])
    core = BridgeCore(task=task, profile=profile, seed=seed)
    ctrl = make_controller(action_space, policy_dt, safety=safety)
    label = claimed_space_in_messages or action_space
    names = list(panda_limits.JOINT_NAMES)
    goal = core.sim.goal
    seq = {"torque": 0}

    with DurableWriter(path, storage=storage) as bag:
        conns = {}
        for topic in (topics.JOINT_STATES, topics.POLICY_ACTION, topics.CONTROLLER_STATE,
                      topics.TORQUE_COMMAND, topics.GOAL, topics.EPISODE_EVENTS, topics.BRIDGE_STATUS,
                      topics.GT_EE_POSE, topics.GT_OBJECT_POSE):
            if topic.name in skip_topics or (topic is topics.GT_OBJECT_POSE and task != "push"):
                continue
            conns[topic.name] = bag.add_connection(topic.name, topic.type)

        def put(topic: topics.Topic, stamp_ns: int, msg: Any) -> None:
            if topic.name in conns:
                bag.serialize_and_write(conns[topic.name], BAG_EPOCH_NS + stamp_ns + RECEIVE_DELAY_NS, msg)

        def header(ns: int, frame: str = ""):
            return T["std_msgs/msg/Header"](stamp=_time(store, ns), frame_id=frame)

        def point(xyz: np.ndarray):
            return T["geometry_msgs/msg/Point"](x=float(xyz[0]), y=float(xyz[1]), z=float(xyz[2]))

        def pose(ns: int, xyz: np.ndarray, quat_wxyz: np.ndarray):
            q = T["geometry_msgs/msg/Quaternion"](w=float(quat_wxyz[0]), x=float(quat_wxyz[1]),
                                                  y=float(quat_wxyz[2]), z=float(quat_wxyz[3]))
            return T["geometry_msgs/msg/PoseStamped"](
                header=header(ns, topics.WORLD_FRAME), pose=T["geometry_msgs/msg/Pose"](position=point(xyz),
                                                                                        orientation=q))

        def ground_truth(ns: int) -> None:
            quat = np.zeros(4)
            mujoco.mju_mat2Quat(quat, core.sim.tcp_rotation().reshape(-1))
            put(topics.GT_EE_POSE, ns, pose(ns, core.sim.tcp_position(), quat))
            if task == "push":
                put(topics.GT_OBJECT_POSE, ns, pose(ns, *core.sim.box_pose()))

        put(topics.EPISODE_EVENTS, 0, T["msg_defs/msg/EpisodeEvent"](
            header=header(0), event="reset", task=task, seed=seed, detail=f"episode {task} seed {seed}"))
        put(topics.GOAL, 0, T["geometry_msgs/msg/PointStamped"](header=header(0, topics.WORLD_FRAME),
                                                                 point=point(goal)))

        def on_tick(tick: Tick) -> None:
            ns = tick.k * 1_000_000
            if joint_states_until is None or tick.t <= joint_states_until:
                put(topics.JOINT_STATES, ns, T["sensor_msgs/msg/JointState"](
                    header=header(ns), name=names, position=tick.q, velocity=tick.qd,
                    effort=tick.tau_measured))
            if tick.k % GROUND_TRUTH_EVERY == 0:
                ground_truth(ns)
            if tick.k % 100 == 0:
                put(topics.BRIDGE_STATUS, ns, T["msg_defs/msg/BridgeStatus"](
                    header=header(ns), mode="lockstep", profile=profile, task=task, sim_time=tick.t,
                    steps=tick.k, commands_applied=core.robot.commands_applied,
                    commands_rejected=core.robot.commands_rejected, commands_late=0, steps_missed=0,
                    watchdog_trips=core.robot.watchdog_trips, braking=core.robot.braking,
                    joint_limit_hits=core.robot.joint_limit_hits))
            for i in tick.actions_applied:
                put(topics.POLICY_ACTION, int(round(action_t[i] * 1e9)), T["msg_defs/msg/PolicyAction"](
                    header=header(int(round(action_t[i] * 1e9))), action_space=label,
                    data=np.asarray(action_data[i], dtype=float), seq=i))
            m = ctrl.step_metrics()
            q_d, qd_d = ctrl.targets
            put(topics.CONTROLLER_STATE, ns, T["msg_defs/msg/ControllerState"](
                header=header(ns), action_space=label, q_desired=q_d, qd_desired=qd_d,
                tracking_error=q_d - tick.q, effort=tick.tau, ecv=m.ecv,
                velocity_violation=m.velocity_violation, acceleration_violation=m.acceleration_violation,
                jerk_violation=m.jerk_violation, nte=float(m.nte), safety_layer_enabled=safety,
                holding=ctrl.holding, joint_state_stale=False, rejected_actions=0,
                loop_period=1e-3, compute_time=0.0))
            put(topics.TORQUE_COMMAND, ns, T["msg_defs/msg/JointTorqueCommand"](
                header=header(ns), seq=seq["torque"], effort=tick.tau))
            seq["torque"] += 1
            bag.flush_if_due()

        run_actions(core, ctrl, action_t, action_data, n_ticks, on_tick)
        end_ns = n_ticks * 1_000_000
        # The state after the last step, as the bridge publishes it, and its ground truth.
        if joint_states_until is None:
            put(topics.JOINT_STATES, end_ns, T["sensor_msgs/msg/JointState"](
                header=header(end_ns), name=names, position=core.sim.q, velocity=core.sim.qd,
                effort=core.sim.tau_measured))
        ground_truth(end_ns)

    episode = ctrl.episode_metrics()
    final = core.sim.box_pose()[0] if task == "push" else core.sim.tcp_position()
    return OnlineMetrics(episode.ecv, episode.nte, episode.steps,
                         float(np.linalg.norm(final - goal)) * 100.0)
