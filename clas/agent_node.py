"""clas_agent: one CLAS agent as a ROS 2 node (a thin rclpy shell over :class:`clas.agent.ClasAgent`).

In: its own arm's ``<ns>/joint_states`` (sensor QoS, taken raw by a thread of the node,
:mod:`panda_common.hot_path`) and ``/pot/pose`` (o_c). Nothing else: no other arm's topics, no ground
truth. Out: msg_defs/PolicyAction (JV, 7 values) on ``<ns>/policy/action`` for its arm's controller.

Timing: 20 Hz of sim time, decided on the joint states themselves (their stamps are the sim time): the
state stamped at a policy step's first physics step (every 50 ms, panda_common.sim_clock) triggers the
step; it is decided once /pot/pose stamped at the same instant is in (the bridge publishes it before the
joint states, so usually at once), or after ``pot_pose_timeout`` of wall time on the latest pose. The
action carries the joint state's stamp, which is what the controller's lockstep barrier waits for
(controller_node.policy_barrier). o_i's TCP pose is computed from the state 1 ms before the step's, as
the environment's is (:meth:`clas.agent.ClasAgent.agent_observation`). A bad message is logged and
dropped; the node keeps running.
"""
from __future__ import annotations

import sys
import threading
import time
from typing import TYPE_CHECKING, Any

from panda_common.parameters import ParameterError, schema_for

if TYPE_CHECKING:
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

SCHEMA = schema_for("clas_agent")
USAGE = SCHEMA.usage("""usage: clas_agent [--help] [--ros-args --params-file clas/config/clas_agent.yaml -p agent:=0]

One agent of a CLAS policy (clas.export): its own arm's joint states and the pot's pose
(/pot/pose) -> msg_defs/PolicyAction (JV) on <ns>/policy/action at 20 Hz of sim time.
""")


FIRST_ACTION = "first action for the policy step at sim time"
# Joint states kept for the take thread: 2 s of the bridge's 10 ms resends at a policy step (see below).
JOINT_STATE_HISTORY = 200


class ConfigError(ValueError):
    pass


def _make_node():
    import numpy as np
    from geometry_msgs.msg import PoseStamped
    from msg_defs.msg import PolicyAction
    from rclpy.clock import Clock, ClockType
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    from clas.agent import CONTROL_HZ, AgentError, ClasAgent
    from clas.decentralised import DEFAULT_POLICY_DIR
    from panda_common import raw_cdr, sim_clock, topics
    from panda_common.hot_path import RawTake, TakeThread, locked
    from panda_common.messages import set_stamp
    from panda_common.panda_limits import JOINT_NAMES
    from sim_bridge.lift_scene import Q_HOME

    class ClasAgentNode(Node):
        def __init__(self) -> None:
            super().__init__("clas_agent")
            p = SCHEMA.declare(self)
            try:
                self.agent = ClasAgent(p.policy_dir or DEFAULT_POLICY_DIR, int(p.agent))
                ns = p.arm_namespace or topics.arm_namespace(int(p.agent))
                self.joint_topic = topics.in_namespace(topics.JOINT_STATES, ns)
                self.action_topic = topics.in_namespace(topics.POLICY_ACTION, ns)
            except (AgentError, ValueError, FileNotFoundError) as e:
                raise ConfigError(str(e)) from e
            self.pot_pose_timeout = float(p.pot_pose_timeout)
            self._joint_names = JOINT_NAMES
            self.lock = threading.Lock()
            self.pub = self.create_publisher(PolicyAction, self.action_topic.name, topics.qos_for(topics.POLICY_ACTION))
            self.create_subscription(PoseStamped, topics.POT_POSE.name, locked(self.lock, self.on_pot_pose),
                                     topics.qos_for(topics.POT_POSE))
            # Every queued state is taken before one is acted on: a policy step whose state is no longer the newest
            # is one the sim has stepped past (it waits at a policy step only for this agent's action; before the
            # first one it goes on without it), and deciding it would send an action for a step that is over.
            # Each state still counts for o_i's lagged TCP pose.
            # A history deep enough for the bridge's resends: while the sim waits at a policy step it republishes
            # that step's state every lockstep_resend_timeout (10 ms), and with the sensor profile's 5 a take
            # thread held off for 40 ms on a loaded host found only copies of it, the state 1 ms before evicted.
            self._joint_states = TakeThread(
                RawTake(self, JointState, self.joint_topic.name,
                        topics.qos_for(topics.JOINT_STATES, depth=JOINT_STATE_HISTORY)),
                raw_cdr.JointStateDecoder().decode, self.on_joint_state,
                lambda error: self._drop("joint state", str(error)), self.lock, "joint_states", drain=True)
            # The first forward pass of a torch module (and the first FK) costs far more than the next ones:
            # paid here, not at the first policy step (where the graph waits for it).
            self.agent.act_on_state(Q_HOME, np.zeros(7), np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]))
            self.create_timer(self.pot_pose_timeout / 4, locked(self.lock, self._on_wait_timer),
                              clock=Clock(clock_type=ClockType.STEADY_TIME))
            self._pose: tuple[int, np.ndarray, np.ndarray] | None = None  # (stamp ns, position, quaternion)
            self._recent: dict[int, np.ndarray] = {}  # q of the latest joint states by stamp (ns)
            self._pending: tuple[int, np.ndarray, np.ndarray, np.ndarray] | None = None  # a step waiting for o_c
            self._pending_since = 0.0
            self._last_step: int | None = None
            self._sent: tuple[int, PolicyAction] | None = None  # the latest action published, by its stamp (ns)
            self.resent = 0
            self.seq = self.published = self.dropped = self.pose_timeouts = self.lagged_pose_misses = 0
            self._last_drop: tuple[str, str] | None = None
            self._last_drop_time = 0.0
            self.get_logger().info(
                f"CLAS agent {self.agent.agent} of {self.agent.policy_dir} ({self.agent.steps} training steps), "
                f"loaded {', '.join(self.agent.loaded_files)}; {self.joint_topic.name} + {topics.POT_POSE.name} "
                f"-> {self.action_topic.name} at {CONTROL_HZ} Hz of sim time")

        def start(self) -> None:
            self._joint_states.start()

        def stop(self) -> None:
            self._joint_states.stop()

        def _drop(self, what: str, reason: str) -> None:
            self.dropped += 1
            # Every new kind of fault is logged; a repeated one (a 1 kHz stream of bad states) once a second.
            now = time.monotonic()
            if (what, reason) != self._last_drop or now - self._last_drop_time > 1.0:
                self.get_logger().error(f"dropped {what}: {reason} [{self.dropped} dropped so far]")
                self._last_drop, self._last_drop_time = (what, reason), now

        # --- inputs ----------------------------------------------------------------
        def on_pot_pose(self, msg: PoseStamped) -> None:
            if msg.header.frame_id not in ("", topics.WORLD_FRAME):
                self._drop("pot pose", f"frame {msg.header.frame_id!r}, expected {topics.WORLD_FRAME!r}")
                return
            p, o = msg.pose.position, msg.pose.orientation
            position, quat = np.array([p.x, p.y, p.z]), np.array([o.w, o.x, o.y, o.z])
            try:
                self.agent.central_observation(position, quat)
            except AgentError as e:
                self._drop("pot pose", str(e))
                return
            self._pose = (msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec, position, quat)
            self._try_decide(time.monotonic())

        def on_joint_state(self, msg: raw_cdr.JointStateFields, newest: bool = True) -> None:
            try:
                names = list(msg.name)
                if names:
                    missing = [n for n in self._joint_names if n not in names]
                    if missing:
                        raise ValueError(f"joints {missing} missing")
                    idx = [names.index(n) for n in self._joint_names]
                else:
                    idx = list(range(len(self._joint_names)))
                q, qd = np.asarray(msg.position)[idx], np.asarray(msg.velocity)[idx]
                self.agent.agent_observation(q, qd)  # the checks (finite, sizes) before it is kept
            except (ValueError, IndexError) as e:
                self._drop("joint state", str(e))
                return
            stamp = msg.sec * 1_000_000_000 + msg.nanosec
            self._recent[stamp] = q.copy()
            for old in [t for t in self._recent if not stamp - 2_000_000 <= t <= stamp]:
                del self._recent[old]  # older ones, or a simulation that went back in time
            step = sim_clock.physics_step(stamp * 1e-9)
            if newest and self._sent is not None and self._sent[0] == stamp:
                # The bridge resends the state it waits at, so the controller may not have this step's action: it
                # can have gone out before the controller's subscription was matched (the publisher's count
                # includes any other subscriber, e.g. an observer). Sent again; a controller ignores a copy.
                self.pub.publish(self._sent[1])
                self.resent += 1
                return
            if not newest or not sim_clock.starts_period(step, CONTROL_HZ) or step == self._last_step:
                return  # stepped past already, mid-step, or a republished state of a step decided already
            # The first decision always takes the step's own q: the agent comes up while the sim waits at a step,
            # and what it finds queued are resends of that state, not the one 1 ms before; a rule, not luck, so
            # the ROS-free twin does the same (clas.decentralised). Later a missing state (best effort) is counted.
            first = self._last_step is None
            q_pose = None if first else self._recent.get(stamp - 1_000_000)
            if q_pose is None:
                q_pose = q  # off by 1 ms of the arm's motion
                self.lagged_pose_misses += 0 if first else 1
            self._last_step = step
            self._pending, self._pending_since = (stamp, q, qd, q_pose), time.monotonic()
            self._try_decide(self._pending_since)

        # --- acting ----------------------------------------------------------------
        def _on_wait_timer(self) -> None:
            if self._pending is not None:
                self._try_decide(time.monotonic())

        def _try_decide(self, wall: float) -> None:
            if self._pending is None or self._pose is None:
                return
            if self.pub.get_subscription_count() == 0:
                # Not yet matched with the controller (discovery is per endpoint): an action sent now is lost,
                # and its step would go by without it. The wait timer tries again.
                return
            stamp, q, qd, q_pose = self._pending
            if self._pose[0] != stamp:
                if wall - self._pending_since < self.pot_pose_timeout:
                    return  # its o_c is on the way
                self.pose_timeouts += 1
                self.get_logger().warning(
                    f"no /pot/pose stamped {stamp * 1e-9:.3f} s within {self.pot_pose_timeout:g} s: acting on the one "
                    f"of {self._pose[0] * 1e-9:.3f} s [{self.pose_timeouts} so far]", throttle_duration_sec=1.0)
            self._pending = None
            action = self.agent.act(self.agent.agent_observation(q, qd, q_pose),
                                    self.agent.central_observation(self._pose[1], self._pose[2]))
            msg = PolicyAction()
            set_stamp(msg.header.stamp, stamp)
            msg.header.frame_id = topics.WORLD_FRAME
            msg.action_space = "JV"
            msg.data = [float(v) for v in action]
            msg.seq = self.seq
            self.seq += 1
            self.pub.publish(msg)
            self._sent = (stamp, msg)
            if self.published == 0:
                # Read by the episode runner (panda_bringup.lift_episode): until this step the controller held the arm.
                self.get_logger().info(f"{FIRST_ACTION} {stamp * 1e-9:.3f} s")
            self.published += 1

    return ClasAgentNode


def main(argv: list[str] | None = None) -> int:
    from panda_common.hot_path import SWITCH_INTERVAL
    from panda_common.node_runner import run_node

    def executor_for(node: Node) -> SingleThreadedExecutor:
        from rclpy.executors import SingleThreadedExecutor
        return SingleThreadedExecutor()

    def on_exit(node: Any) -> None:
        node.stop()
        print(f"[clas_agent] agent {node.agent.agent}: took {node._joint_states.take.taken} joint states, "
              f"published {node.published} actions ({node.resent} resent while "
              f"the sim waited at their step), dropped {node.dropped} "
              f"messages, {node.pose_timeouts} pot-pose timeouts, {node.lagged_pose_misses} steps after the first "
              f"without the state 1 ms before", flush=True)

    def make_node():
        import torch
        torch.set_num_threads(1)  # a 2x128 MLP per 50 ms: one thread, no contention with the 1 kHz nodes
        return _make_node()()

    return run_node("clas_agent", USAGE, argv, make_node, config_errors=(ConfigError, ParameterError),
                    executor_for=executor_for, on_exit=on_exit, on_start=lambda node: node.start(),
                    switch_interval=SWITCH_INTERVAL)


if __name__ == "__main__":
    sys.exit(main())
