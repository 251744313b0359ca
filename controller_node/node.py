"""``controller``: the 1 kHz action-space controller node (a thin rclpy shell over controller_node.loop).

In: /joint_states (sensor QoS), /policy/action, and for the RMP space /goal (the
baseline attractor's TCP goal). Out: /panda/torque_command
(gravity-free, the robot side adds g(q)), /controller/state.
Both modes tick once per arriving joint state, as a libfranka controller answers every
robot state within its millisecond, and stamp the torque with that state's stamp; a
watchdog timer reports missing joint states. ``realtime``: the robot (the sim bridge's
wall-clock 1 kHz loop) sets the pace and action ages are wall time; ``lockstep``: the sim
bridge steps once per torque command, action ages count control ticks, and the policy
barrier may hold a tick until the policy's action for that step has come.
The 1 kHz path is raw: /joint_states taken as CDR bytes by a thread of the node
(:mod:`panda_common.hot_path`, decoded by :mod:`panda_common.raw_cdr`) and torques
published pre-serialized; the executor serves the rest.
"""
from __future__ import annotations

import dataclasses
import sys
import threading
import time
from typing import TYPE_CHECKING, Any

import numpy as np

from controller_node.config import ControllerConfig
from controller_node.loop import ControlLoop, LoopSettings, TickResult
from controller_node.policy_barrier import PolicyBarrier
from panda_common import panda_limits, sim_clock, topics
from panda_common.messages import set_stamp, stamp_ns, stamp_s
from panda_common.parameters import schema_for

if TYPE_CHECKING:
    from rclpy.node import Node

SCHEMA = schema_for("controller")
USAGE = SCHEMA.usage("""usage: controller [--help] [--ros-args --params-file controller.yaml -p name:=value ...]

The 1 kHz action-space controller of thesis chapter 6: turns each policy action
(/policy/action, msg_defs/PolicyAction) into gravity-free joint torques
(/panda/torque_command) from /joint_states, and publishes /controller/state.
""")
PARAMETERS: dict[str, object] = SCHEMA.defaults()
RMP_PARAMETERS = tuple(name for name in PARAMETERS if name.startswith("rmp_"))


def settings_from_parameters(values: dict) -> tuple[LoopSettings, int]:
    """Validated loop settings from ROS parameter values (raises ValueError with the reason)."""
    c = [float(x) for x in values["c"]]
    config = ControllerConfig(
        stiffness=values["stiffness"], damping=values["damping"],
        c=None if c in ([], [0.0]) else c,
        velocity_scale=float(values["velocity_scale"]),
        workspace_low=values["workspace_low"], workspace_high=values["workspace_high"],
        max_linear_speed=float(values["max_linear_speed"]),
        max_linear_acceleration=float(values["max_linear_acceleration"]),
        cartesian_gain=float(values["cartesian_gain"]), orientation_gain=float(values["orientation_gain"]),
        nullspace_gain=float(values["nullspace_gain"]), ik_damping=float(values["ik_damping"]),
        safety=bool(values["safety_layer"]), rate_limiter=str(values["rate_limiter"]),
        robot_model=str(values["robot_model"]),
        lowpass_cutoff=float(values["lowpass_cutoff"]), torque_rate_limit=bool(values["torque_rate_limit"]),
        **{name: (bool(values[name]) if name == "rmp_baseline" else float(values[name])) for name in RMP_PARAMETERS})
    settings = LoopSettings(
        action_space=str(values["action_space"]), policy_rate=float(values["policy_rate"]),
        control_rate=float(values["control_rate"]), mode=str(values["mode"]),
        action_timeout=float(values["action_timeout"]),
        joint_state_timeout=float(values["joint_state_timeout"]), config=config)
    # Fails now, not at the first tick: the space's c must fit its dimension.
    ControlLoop(settings)
    PolicyBarrier(settings.policy_rate, float(values["policy_barrier_timeout"]))
    divider = int(values["state_publish_divider"])
    if divider < 1:
        raise ValueError(f"state_publish_divider must be >= 1, got {divider}")
    return settings, divider


def _make_node(rclpy_node_cls: type[Node]):
    from geometry_msgs.msg import PointStamped
    from msg_defs.msg import ControllerState, JointTorqueCommand, PolicyAction
    from sensor_msgs.msg import JointState

    from panda_common import raw_cdr
    from panda_common.hot_path import RawTake, TakeThread

    class ControllerNode(rclpy_node_cls):
        def __init__(self) -> None:
            super().__init__("controller")
            values = dataclasses.asdict(SCHEMA.declare(self))
            self.settings, self.divider = settings_from_parameters(values)
            # The arm's own topics in a multi-arm graph (panda_common.topics.in_namespace); /goal stays shared.
            ns = str(values["arm_namespace"])
            self.topics = {t.name: topics.in_namespace(t, ns) for t in topics.ARM_TOPICS}
            joint_states, torque_command, policy_action, controller_state = (
                self.topics[t.name] for t in (topics.JOINT_STATES, topics.TORQUE_COMMAND, topics.POLICY_ACTION,
                                              topics.CONTROLLER_STATE))
            self.loop = ControlLoop(self.settings)
            self.lockstep = self.settings.mode == "lockstep"
            self.barrier = (PolicyBarrier(self.settings.policy_rate, float(values["policy_barrier_timeout"]),
                                          bool(values["policy_barrier_at_start"]))
                            if self.lockstep and bool(values["lockstep_policy_barrier"]) else None)
            self._held = None  # the joint state whose tick waits at the barrier
            self._state_stamp = None
            self._ticked_ns: int | None = None  # lockstep: the stamp of the joint state last ticked on
            self.duplicate_states = 0
            self.duplicate_actions = 0
            self._last_action: tuple | None = None  # stamp, seq, space and data of the last action taken
            self.late_ticks = 0
            self.torque_pub = self.create_publisher(
                JointTorqueCommand, torque_command.name, topics.qos_for(topics.TORQUE_COMMAND))
            self.state_pub = self.create_publisher(
                ControllerState, controller_state.name, topics.qos_for(topics.CONTROLLER_STATE))
            # The 1 kHz stream is taken raw by the node's own thread (panda_common.hot_path), never
            # by the executor, which serves the 60 Hz actions, the goal and the watchdog.
            self.lock = threading.Lock()
            self._joint_states = TakeThread(
                RawTake(self, JointState, joint_states.name, topics.qos_for(topics.JOINT_STATES),
                        poll=values["take_wait"] == "poll"),
                raw_cdr.JointStateDecoder().decode, self._on_joint_state, self._bad_joint_state, self.lock,
                "joint_states")
            self._torque_encoder = raw_cdr.JointTorqueCommandEncoder(panda_limits.N_JOINTS)
            self._torque_bytes: bytes | None = None
            self.bad_joint_states = 0
            self.create_subscription(PolicyAction, policy_action.name, self._on_action,
                                     topics.qos_for(topics.POLICY_ACTION))
            self._logged_goal = None
            if self.loop.needs_goal:
                self.create_subscription(PointStamped, topics.GOAL.name, self._on_goal, topics.qos_for(topics.GOAL))
            self._state_msg = ControllerState()
            self._state_msg.action_space = self.settings.action_space
            self._state_msg.safety_layer_enabled = self.settings.config.safety
            self._seq = 0
            self._last_tick = None
            self._last_period = 0.0
            self._last_compute = 0.0
            self._was_stale = True
            self._state_at_steps = bool(values["state_at_policy_steps"])
            self._was_holding = False
            # (result, stamp, policy period) of the last tick, while its state is unpublished
            self._last_result: tuple[TickResult, int, int] | None = None
            # Both modes tick once per joint state, as a libfranka controller answers each robot state;
            # the watchdog ticks only while they are missing. Wall time: on sim time a ROS-clock
            # timer stops with the clock, and a stalled sim or a barrier wait is when it must run.
            from rclpy.clock import Clock, ClockType
            self.create_timer(self.settings.joint_state_timeout / 2, self._watchdog,
                              clock=Clock(clock_type=ClockType.STEADY_TIME))
            self.get_logger().info(
                f"controller{' of ' + ns if ns else ''}: {self.settings.config.robot_model} {self.settings.action_space} "
                f"({self.loop.controller.dim}-D), "
                f"{self.settings.mode} at {self.settings.control_rate:g} Hz, "
                f"safety layer {'on' if self.settings.config.safety else 'off'}")

        # --- callbacks -----------------------------------------------------------
        def _action_clock(self) -> float:
            return self.loop.control_time if self.lockstep else time.monotonic()

        # --- the 1 kHz joint-state thread ----------------------------------------
        def start(self) -> None:
            self._joint_states.start()

        def stop(self) -> None:
            self._joint_states.stop()

        def _bad_joint_state(self, error: ValueError) -> None:
            self.bad_joint_states += 1
            self.get_logger().error(f"joint state rejected: {error} [{self.bad_joint_states} so far]",
                                    throttle_duration_sec=1.0)

        def _on_joint_state(self, msg: raw_cdr.JointStateFields) -> None:
            error = self.loop.joint_state(msg.name, msg.position, msg.velocity, time.monotonic())
            if error:
                self.get_logger().error(error, throttle_duration_sec=1.0)
                return
            stamp = msg.sec * 1_000_000_000 + msg.nanosec
            if self.lockstep:
                if stamp == self._ticked_ns:
                    # The sim republished the state it waits on (its resend timeout): our command was
                    # late or lost. Ticking again would integrate the RMP/velocity targets one period
                    # too far and, where the sim applies every command, step it twice; answer with the
                    # same command instead (a sim with lockstep_require_stamp drops it if the first
                    # one got through).
                    self.duplicate_states += 1
                    if self._torque_bytes is not None:
                        self.torque_pub.publish(self._torque_bytes)
                    return
                self._state_stamp = stamp
                if self.barrier is not None and self.barrier.hold(stamp * 1e-9, time.monotonic()):
                    self._held = msg
                    return
            else:
                self._state_stamp = stamp
            self._tick()

        def _on_action(self, msg: PolicyAction) -> None:
            with self.lock:
                self._take_action(msg)

        def _take_action(self, msg: PolicyAction) -> None:
            key = (msg.header.stamp.sec, msg.header.stamp.nanosec, msg.seq, msg.action_space, tuple(msg.data))
            if self.lockstep and key == self._last_action:
                # In lockstep a policy resends its action while the sim waits at the step it was for (its first
                # copy may have gone out before this subscription was matched, clas.agent_node): the very
                # message taken last is not taken twice. A rejected one is never a copy (each is counted), and
                # in realtime a repeated message is taken as any other.
                self.duplicate_actions += 1
                return
            error = self.loop.action(msg.action_space, msg.data, self._action_clock())
            self._last_action = None if error else key
            if error:
                self.get_logger().error(f"{error} (seq {msg.seq})")
            elif self.barrier is not None and self.barrier.action(stamp_s(msg.header.stamp)):
                self._release()

        def _on_goal(self, msg: PointStamped) -> None:
            with self.lock:
                self._take_goal(msg)

        def _take_goal(self, msg: PointStamped) -> None:
            if msg.header.frame_id not in ("", topics.WORLD_FRAME):
                error = f"goal rejected: frame {msg.header.frame_id!r}, expected {topics.WORLD_FRAME!r}"
            else:
                error = self.loop.goal([msg.point.x, msg.point.y, msg.point.z])
            if error:
                self.get_logger().error(error)
            elif self._logged_goal != (msg.point.x, msg.point.y, msg.point.z):  # it is republished every second
                self._logged_goal = (msg.point.x, msg.point.y, msg.point.z)
                self.get_logger().info(f"RMP goal {msg.point.x:.3f} {msg.point.y:.3f} {msg.point.z:.3f}")

        def _release(self) -> None:
            held, self._held = self._held, None
            if held is not None:
                # The sim is still at this state (it waits for our torque): it is fresh.
                self.loop.joint_state(held.name, held.position, held.velocity, time.monotonic())
                self._tick()

        def _watchdog(self) -> None:
            with self.lock:
                self._check_inputs()

        def _check_inputs(self) -> None:
            if self.barrier is not None and self.barrier.waiting:
                if self.barrier.expired(time.monotonic()):
                    if self.barrier.armed:  # armed at start, no action yet
                        self.get_logger().info(
                            f"waiting for the policy's first action: one policy step per "
                            f"{self.barrier.timeout:g} s until it comes", once=True)
                    else:
                        self.get_logger().warn(
                            f"no policy action for {self.barrier.timeout:g} s at a policy step: going on "
                            f"without it (barrier off until the next action; {self.barrier.timeouts} so far)")
                    self._release()
                return
            if self.loop.joint_state_stale(time.monotonic()):
                self._tick()

        def _tick(self) -> None:
            start = time.monotonic()
            if self._last_tick is not None:
                self._last_period = start - self._last_tick
                if not self.lockstep and self._last_period > 2.0 * self.settings.control_dt:
                    # Realtime: a tick more than a period after it was due (the robot's state came
                    # late, or this node did not run in time).
                    self.late_ticks += 1
            self._last_tick = start
            # Stamped with the joint state the tick computed from (its stamp, the sim time in the
            # graph; /clock, another topic, may lag it): the robot side sees which state a command
            # answers. A watchdog tick without a state: the node clock.
            stamp = self._state_stamp if self._state_stamp is not None else stamp_ns(self.get_clock().now().to_msg())
            period = self._policy_period(stamp) if self._state_at_steps else 0
            if self._last_result is not None and period != self._last_result[2]:
                # The previous tick was the last of its policy period (on the sim-time grid of
                # panda_common.sim_clock): its state, with that period's ECV flags and the previous
                # step's NTE, is the one bags.metrics reads for the step. Published before this
                # tick changes the controller's targets.
                self._publish_state(*self._last_result[:2])
                self._last_result = None
            result = self.loop.tick(start, self._action_clock())
            stale_changed = result.joint_state_stale != self._was_stale
            if stale_changed:
                if result.joint_state_stale:
                    self.get_logger().warn(
                        f"no joint state for {self.settings.joint_state_timeout * 1e3:.0f} ms: "
                        "publishing no torque (the robot brakes)")
                else:
                    self.get_logger().info("joint states back: holding the measured position")
                self._was_stale = result.joint_state_stale
            if self._state_stamp is not None and result.effort is not None:
                self._ticked_ns = stamp
            if result.effort is not None:
                self._seq += 1
                sec, nanosec = divmod(stamp, 1_000_000_000)
                self._torque_bytes = self._torque_encoder.encode(sec, nanosec, self._seq, result.effort)
                self.torque_pub.publish(self._torque_bytes)
            changed = stale_changed or result.holding != self._was_holding
            self._was_holding = result.holding
            if result.joint_state_stale or changed or self.loop.ticks % self.divider == 0:
                self._publish_state(result, stamp)
                self._last_result = None
            elif result.effort is not None and self._state_at_steps:
                self._last_result = (result, stamp, period)
            self._last_compute = time.monotonic() - start

        def _policy_period(self, stamp: int) -> int:
            return sim_clock.period_of(round(stamp / 1e6), self.settings.policy_rate)

        def _publish_state(self, result: TickResult, stamp: int) -> None:
            msg = self._state_msg
            set_stamp(msg.header.stamp, stamp)
            msg.q_desired = result.q_desired.tolist()
            msg.qd_desired = result.qd_desired.tolist()
            msg.tracking_error = result.tracking_error.tolist()
            msg.effort = (result.effort if result.effort is not None else np.zeros(panda_limits.N_JOINTS)).tolist()
            m = result.metrics
            msg.ecv, msg.velocity_violation = m.ecv, m.velocity_violation
            msg.acceleration_violation, msg.jerk_violation = m.acceleration_violation, m.jerk_violation
            msg.nte = float(m.nte)
            msg.holding = result.holding
            msg.joint_state_stale = result.joint_state_stale
            msg.rejected_actions = result.rejected_actions
            msg.loop_period = self._last_period
            # The previous tick's full compute time (this tick's ends after publishing).
            msg.compute_time = self._last_compute
            self.state_pub.publish(msg)

    return ControllerNode


def main(argv: list[str] | None = None) -> int:
    from rclpy.node import Node

    from panda_common.hot_path import SWITCH_INTERVAL
    from panda_common.node_runner import run_node
    # Any construction error is a configuration error: the schema's and the settings' checks
    # raise ValueError with the one-line reason.
    def on_exit(node: Any) -> None:
        node.stop()
        barrier = node.barrier
        print(f"[controller] {node.loop.ticks} ticks" + (f" ({node.late_ticks} late)" if not node.lockstep else "")
              + f", {node.duplicate_states} republished joint states answered "
              f"with the same command" + (f", policy barrier: {barrier.waits} waits, {barrier.timeouts} timeouts, "
                                          f"{barrier.startup_steps} steps before the first action"
                                          if barrier is not None else "")
              + f", {node.duplicate_actions} repeated actions ignored", flush=True)

    return run_node("controller", USAGE, (sys.argv[1:] if argv is None else argv[1:]),
                    lambda: _make_node(Node)(), config_errors=(Exception,), on_exit=on_exit,
                    on_start=lambda node: node.start(), switch_interval=SWITCH_INTERVAL)

if __name__ == "__main__":
    sys.exit(main())
