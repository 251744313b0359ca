"""policy: a thin rclpy shell over :class:`policy_node.runtime.PolicyRuntime`.

Subscribes JOINT_STATES, GOAL and, for push, the box position (the tracker's
OBJECT_POSITION, or with ``object_source: ground_truth`` the simulator's
GT_OBJECT_POSE, for debugging), for ``task: obstacle`` the beta-VAE latent
(LATENT_STATE, :class:`policy_node.obstacle.runtime.ObstacleRuntime`); publishes msg_defs/PolicyAction on
POLICY_ACTION at ``rate_hz`` on the node clock (wall time, or /clock with
``use_sim_time``). When an input is missing or stale it publishes nothing (the
controller then holds the arm) and says so once; it says so again when it
resumes. A bad message is logged and dropped; the node keeps running.
"""
from __future__ import annotations

import dataclasses
import sys
import threading
from typing import TYPE_CHECKING, Any

from panda_common.messages import set_stamp, stamp_s
from panda_common.parameters import ParameterError, schema_for

if TYPE_CHECKING:
    from builtin_interfaces.msg import Time
    from rclpy.executors import Executor
    from rclpy.node import Node

    from policy_node.runtime import PolicyRuntime

SCHEMA = schema_for("policy")
USAGE = SCHEMA.usage("""usage: policy [--help] [--ros-args --params-file policy_node/config/policy.yaml]

Run a trained policy: /joint_states + /goal (+ the box position for push, the
beta-VAE latent for obstacle) -> msg_defs/PolicyAction on /policy/action at 60 Hz.
Stops publishing while an input is stale.
""")


class ConfigError(ValueError):
    pass


def default_policy_path(task: str, action_space: str, robot_model: str = "panda") -> str:
    if task == "obstacle":
        from policy_node.obstacle.runtime import DEFAULT_POLICY
        return str(DEFAULT_POLICY)
    from policy_node.policy_store import policy_dir
    return str(policy_dir(task, action_space, robot_model=robot_model) / "model.zip")


def make_runtime(p: dict) -> PolicyRuntime:
    """The runtime for the node's parameters (``rate_hz`` removed); ConfigError on a bad setting."""
    p = dict(p)
    if not p["policy_path"]:
        p["policy_path"] = default_policy_path(p["task"], p["action_space"], p.get("robot_model", "panda"))
    timeouts = {k: float(v) for k, v in p.items() if "timeout" in k}
    try:
        if p["task"] == "obstacle":
            from controller_node.spaces import RMP_SPACE
            from policy_node.obstacle.runtime import ObstacleRuntime, ObstacleRuntimeConfig
            if p["action_space"] != RMP_SPACE:
                raise ValueError(f"task obstacle acts in the RMP space, configured action_space is "
                                 f"{p['action_space']!r}")
            if p.get("robot_model", "panda") != "panda" or p.get("goal_source", "topic") != "topic":
                raise ValueError("task obstacle runs on the Panda with its goal on /goal "
                                 "(robot_model panda, goal_source topic)")
            return ObstacleRuntime(ObstacleRuntimeConfig(
                policy_path=p["policy_path"], joint_state_timeout=timeouts["joint_state_timeout"],
                latent_timeout=timeouts["latent_timeout"], goal_timeout=timeouts["goal_timeout"]))
        from policy_node.runtime import PolicyRuntime, RuntimeConfig
        timeouts.pop("latent_timeout")
        return PolicyRuntime(RuntimeConfig(**{**{k: v for k, v in p.items() if "timeout" not in k}, **timeouts}))
    except (ValueError, FileNotFoundError, KeyError) as e:
        raise ConfigError(str(e)) from e


def _make_node():
    import time

    import numpy as np
    from geometry_msgs.msg import PointStamped, PoseStamped
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    from msg_defs.msg import LatentState, PolicyAction
    from policy_node.action_delay import ActionDelay
    from panda_common.tasks.observation import box_yaw
    from panda_common import panda_limits, raw_cdr, sim_clock
    from panda_common.hot_path import RawTake, TakeThread, locked
    from panda_common.topics import (GOAL, GT_OBJECT_POSE, JOINT_STATES, LATENT_STATE, OBJECT_POSITION,
                                   POLICY_ACTION, WORLD_FRAME, qos_for)

    class PolicyNode(Node):
        def __init__(self) -> None:
            super().__init__("policy")
            p = dataclasses.asdict(SCHEMA.declare(self))
            rate = p.pop("rate_hz")
            camera_rate, wait_timeout = p.pop("camera_rate"), p.pop("latent_wait_timeout")
            self._delay = ActionDelay(p.pop("action_delay"))
            self._sim_time = bool(self.get_parameter("use_sim_time").value)
            self.frame_sync = None
            # On sim time a step that takes a camera frame waits for what the perception node made of
            # it: the obstacle policy for its latent, the push policy for the tracker's box (each
            # stamped with its image), so that a lockstep episode is the same on a loaded machine.
            perceives = p["task"] == "obstacle" or (p["task"] == "push" and p["object_source"] == "tracker")
            if camera_rate > 0 and perceives and self._sim_time:
                from policy_node.obstacle.frame_sync import FrameSync
                try:
                    self.frame_sync = FrameSync(camera_rate, rate, wait_timeout)
                except ValueError as e:
                    raise ConfigError(str(e)) from e
            self.runtime = make_runtime(p)
            self.config = self.runtime.config
            self.task = p["task"]
            self.action_space = p["action_space"]
            self._joint_names = self.runtime.spec.limits.joint_names if self.task != "obstacle" else \
                panda_limits.JOINT_NAMES
            self.seq = 0
            self.published = 0
            self.dropped = 0
            self._quiet_reason: str | None = "starting"
            self.pub = self.create_publisher(PolicyAction, POLICY_ACTION.name, qos_for(POLICY_ACTION))
            # The 1 kHz joint states are taken raw by a thread of the node (panda_common.hot_path):
            # decoding the few fields needed costs microseconds, where the executor and a Python
            # message per state cost a good part of a core. Everything else runs on the executor;
            # one lock keeps the two apart.
            self.lock = threading.Lock()
            self._joint_states = TakeThread(
                RawTake(self, JointState, JOINT_STATES.name, qos_for(JOINT_STATES)),
                raw_cdr.JointStateDecoder().decode, self.on_joint_state,
                lambda error: self._drop("joint state", str(error)), self.lock, "joint_states")
            self._goal_pub = None
            if getattr(self.config, "goal_source", "topic") == "sample":
                # No scene: this node is where the episode's goal comes from (docs/franka.md).
                from policy_node.runtime import sample_reach_goal
                self._goal = sample_reach_goal(self.config.goal_seed)
                self.runtime.set_goal(self._goal, self._now())
                self._goal_pub = self.create_publisher(PointStamped, GOAL.name, qos_for(GOAL))
                self.create_timer(1.0, self._publish_goal)
                self.get_logger().info(f"goal of episode {self.config.goal_seed} drawn from the reach goal "
                                       f"distribution: {' '.join(f'{v:.3f}' for v in self._goal)}; "
                                       f"published on {GOAL.name} once a second")
            else:
                self.create_subscription(PointStamped, GOAL.name, locked(self.lock, self.on_goal), qos_for(GOAL))
            if self.runtime.needs_object:
                if self.config.object_source == "tracker":
                    self.create_subscription(PointStamped, OBJECT_POSITION.name, locked(self.lock, self.on_object_point),
                                             qos_for(OBJECT_POSITION))
                else:
                    self.create_subscription(PoseStamped, GT_OBJECT_POSE.name, locked(self.lock, self.on_object_pose),
                                             qos_for(GT_OBJECT_POSE))
            if self.task == "obstacle":
                self.create_subscription(LatentState, LATENT_STATE.name, locked(self.lock, self.on_latent),
                                         qos_for(LATENT_STATE))
            self.rate = rate
            self._last_step = None
            # On simulation time every joint state also triggers the step it starts, so
            # the policy acts at exactly `rate` Hz of sim time however slowly /clock
            # advances in wall time (rclpy's sim-time timer skips periods under load);
            # the timer then only covers what no joint state triggers (stale inputs).
            self._state_stamp = 0.0
            self.create_timer(1.0 / rate, locked(self.lock, self.on_timer))
            if self.frame_sync is not None:
                # Wall time: sim time stands still while the step waits for its latent.
                from rclpy.clock import Clock, ClockType
                self.create_timer(wait_timeout / 4, locked(self.lock, self._on_frame_wait),
                                  clock=Clock(clock_type=ClockType.STEADY_TIME))
            info = self.runtime.info
            if self.task == "obstacle":
                what = (f"obstacle/RMP {info['mode']} ({info['algorithm']}), {info['training']['steps']} steps, "
                        f"latent {self.runtime.latent_dim}-D")
            else:
                what = (f"{info['task']}/{info['action_space']}, seed {info.get('seed')}, {info.get('steps')} steps, "
                        f"observation {self.runtime.spec.name} v{self.runtime.spec.version}")
            self.get_logger().info(f"policy {self.config.policy_path}: {what}; "
                                   f"publishing {POLICY_ACTION.name} at {rate:g} Hz")

        def start(self) -> None:
            self._joint_states.start()

        def stop(self) -> None:
            self._joint_states.stop()

        def _now(self) -> float:
            now = self.get_clock().now().nanoseconds * 1e-9
            # On sim time the latest joint state's stamp counts as "now" even where /clock,
            # another topic, has not caught up: the step a joint state starts is then decided
            # on that state, and the action carries its stamp (the controller's lockstep
            # barrier waits for exactly that, controller_node.policy_barrier).
            return max(now, self._state_stamp) if self._sim_time else now

        def _drop(self, what: str, reason: str) -> None:
            self.dropped += 1
            self.get_logger().error(f"dropped {what}: {reason} [{self.dropped} dropped so far]")

        def on_joint_state(self, msg: raw_cdr.JointStateFields) -> None:
            try:
                if msg.name:
                    missing = [n for n in self._joint_names if n not in msg.name]
                    if missing:
                        raise ValueError(f"joints {missing} missing")
                    idx = [list(msg.name).index(n) for n in self._joint_names]
                else:
                    idx = list(range(7))
                if len(msg.position) < len(idx) or len(msg.velocity) < len(idx):
                    raise ValueError(f"{len(msg.position)} positions, {len(msg.velocity)} velocities")
                q = np.array([msg.position[i] for i in idx])
                qd = np.array([msg.velocity[i] for i in idx])
                self.runtime.set_joint_state(q, qd, self._now())
            except (ValueError, IndexError) as e:
                self._drop("joint state", str(e))
                return
            if self._sim_time:
                stamp = msg.sec + msg.nanosec * 1e-9
                if stamp < self._state_stamp - 1.0:
                    self._state_stamp = stamp  # sim time went back by more than a resend: a new simulation
                    if self.frame_sync is not None:
                        self.frame_sync.restart()
                self._state_stamp = max(self._state_stamp, stamp)
                self.on_timer()

        def _check_frame(self, frame: str) -> None:
            if frame not in ("", WORLD_FRAME):
                raise ValueError(f"frame {frame!r}, expected {WORLD_FRAME!r}")

        def _publish_goal(self) -> None:
            msg = PointStamped()
            msg.header.frame_id = WORLD_FRAME
            set_stamp(msg.header.stamp, self.get_clock().now().nanoseconds)
            msg.point.x, msg.point.y, msg.point.z = (float(v) for v in self._goal)
            self._goal_pub.publish(msg)

        def on_goal(self, msg: PointStamped) -> None:
            try:
                self._check_frame(msg.header.frame_id)
                self.runtime.set_goal(np.array([msg.point.x, msg.point.y, msg.point.z]), self._now())
                self.get_logger().info(f"goal {msg.point.x:.3f} {msg.point.y:.3f} {msg.point.z:.3f}")
            except ValueError as e:
                self._drop("goal", str(e))

        def on_object_point(self, msg: PointStamped) -> None:
            try:
                self._check_frame(msg.header.frame_id)
                self.runtime.set_object(np.array([msg.point.x, msg.point.y, msg.point.z]), self._now())
            except ValueError as e:
                self._drop("object position", str(e))
                return
            self._perceived(msg.header.stamp)

        def on_object_pose(self, msg: PoseStamped) -> None:
            try:
                self._check_frame(msg.header.frame_id)
                p, o = msg.pose.position, msg.pose.orientation
                self.runtime.set_object(np.array([p.x, p.y, p.z]), self._now(), yaw=box_yaw(np.array([o.w, o.x, o.y, o.z])))
            except ValueError as e:
                self._drop("object pose", str(e))

        def on_latent(self, msg: LatentState) -> None:
            try:
                self.runtime.set_latent(np.asarray(msg.mean, dtype=float), self._now())
            except ValueError as e:
                self._drop("latent", str(e))
                return
            self._perceived(msg.header.stamp)

        def _perceived(self, stamp: Time) -> None:
            """The latent or tracked box of the image stamped ``stamp`` is in: a waiting step may go on."""
            if self.frame_sync is not None:
                self.frame_sync.latent(stamp_s(stamp))
                if self.frame_sync.waiting:
                    self.on_timer()

        def _on_frame_wait(self) -> None:
            if self.frame_sync.waiting:
                timeouts = self.frame_sync.timeouts
                self.on_timer()
                if self.frame_sync.timeouts > timeouts:
                    self.get_logger().warning(
                        f"no {'latent' if self.task == 'obstacle' else 'tracked box'} of the camera frame at {self._now():.3f} s within "
                        f"{self.frame_sync.timeout:g} s: acting on the previous one "
                        f"[{self.frame_sync.timeouts} so far]", throttle_duration_sec=1.0)

        def on_timer(self) -> None:
            now = self._now()
            if self._sim_time:
                # The training environments' grid (panda_common.sim_clock): step k starts at physics
                # step floor(k 1000 / rate), 16 or 17 ms after the previous one, and is decided on
                # the joint state stamped there. /clock (another topic) can run a step ahead of the
                # joint states: deciding then would act on the previous step's last state.
                physics = sim_clock.physics_step(self._state_stamp)
                step = sim_clock.period_of(physics, self.rate)
                if sim_clock.period_of(sim_clock.physics_step(now), self.rate) > step:
                    reason = self.runtime.missing_or_stale(now)  # no joint state for this step yet
                    if reason is not None and reason != self._quiet_reason:
                        self.get_logger().warning(f"not publishing: {reason}")
                        self._quiet_reason = reason
                    return
                now = self._state_stamp
            else:
                step = int(np.floor(now * self.rate + 1e-6))
            if step == self._last_step:
                return  # this policy step has been decided already
            if self._quiet_reason is not None and self._sim_time and not sim_clock.grid_restarts(physics, self.rate):
                # A first action (after starting or going quiet) waits for the joint state that
                # starts a step where the 60 Hz grid restarts (every 50 ms of sim time; such a state
                # always starts a step), so that the actions from it on keep the grid of a training
                # episode from reset: 16, 17, 17 ms. (One decided mid-step was held into the next
                # period and put the next ones off it.)
                return
            if self.frame_sync is not None and not self.frame_sync.ready(
                    step, self._quiet_reason is not None, time.monotonic()):
                return
            if self._last_step is not None and step < self._last_step:
                self._delay.reset()  # sim time went back: another episode
            self._last_step = step
            try:
                action, reason = self.runtime.decide(now)
            except ValueError as e:
                action, reason = None, f"bad observation: {e}"
            if action is None:
                if reason != self._quiet_reason:
                    self.get_logger().warning(f"not publishing: {reason}")
                    self._quiet_reason = reason
                return
            if self._quiet_reason is not None:
                self.get_logger().info("inputs fresh: publishing actions")
                self._quiet_reason = None
                self._delay.reset()  # a new start: no decision of before the silence goes out after it
            action = self._delay(action)
            msg = PolicyAction()
            set_stamp(msg.header.stamp, round(now * 1e9))
            msg.header.frame_id = WORLD_FRAME
            msg.action_space = self.action_space
            msg.data = action.tolist()
            msg.seq = self.seq
            self.seq += 1
            self.pub.publish(msg)
            self.published += 1

    return PolicyNode


def main(argv: list[str] | None = None) -> int:
    from panda_common.hot_path import SWITCH_INTERVAL
    from panda_common.node_runner import run_node

    def executor_for(node: Node) -> Executor:
        # EventsExecutor (low latency) for wall time; its timers do not follow /clock,
        # so on simulation time the node spins a SingleThreadedExecutor.
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.experimental import EventsExecutor
        return SingleThreadedExecutor() if node.get_parameter("use_sim_time").value else EventsExecutor()

    def on_exit(node: Any) -> None:
        node.stop()
        sync = node.frame_sync
        print(f"[policy] published {node.published} actions, dropped {node.dropped} messages"
              + (f", waited for {sync.waits} frames' latents ({sync.timeouts} timed out)" if sync else ""), flush=True)

    return run_node("policy", USAGE, argv, lambda: _make_node()(), config_errors=(ConfigError, ParameterError),
                    executor_for=executor_for, on_exit=on_exit, on_start=lambda node: node.start(),
                    switch_interval=SWITCH_INTERVAL)

if __name__ == "__main__":
    sys.exit(main())
