"""lift_bridge: the multi-arm lifting scene as one ROS 2 node hosting every arm (a thin shell over LiftBridgeCore).

Per arm i, the single-arm bridge's interface under its namespace (:func:`panda_common.topics.in_namespace`):
takes gravity-free joint torques on /arm_<i>/panda/torque_command and publishes /arm_<i>/joint_states
every physics step, with the single-arm topics' types and QoS. For the scene: /pot/pose (o_c of the
agents, sensor QoS) at ``pot_pose_rate``, /sim/ground_truth/pot_pose (evaluation only), /clock,
/sim/events; serves /sim/reset. Lockstep only: a physics step runs once every arm's command stamped
with the current sim time has arrived (a command for an older state is dropped as stale); without them
for ``lockstep_resend_timeout`` the same states go out again.
"""
from __future__ import annotations

import sys
import threading
import time
from typing import TYPE_CHECKING

import numpy as np

from panda_common.hot_path import SWITCH_INTERVAL
from panda_common.messages import set_stamp
from panda_common.node_runner import run_node
from panda_common.parameters import schema_for

if TYPE_CHECKING:
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

SCHEMA = schema_for("lift_bridge")
USAGE = SCHEMA.usage("""usage: lift_bridge [--help] [--ros-args --params-file sim_bridge/config/lift_bridge.yaml]

The CLAS lifting scene (several Pandas holding one pot) standing in for the robots, in lockstep:
arm i takes gravity-free joint torques on /arm_<i>/panda/torque_command and publishes
/arm_<i>/joint_states; the scene publishes /pot/pose, /sim/ground_truth/pot_pose, /clock and
/sim/events, and serves /sim/reset (msg_defs/ResetEpisode; task "" or the scene's name).
""")


def main(args: list[str] | None = None) -> int:
    def single_threaded(node: Node) -> SingleThreadedExecutor:
        from rclpy.executors import SingleThreadedExecutor
        return SingleThreadedExecutor()

    return run_node("lift_bridge", USAGE, args, lambda: _node_class()(), executor_for=single_threaded,
                    on_start=lambda node: node.start(), on_exit=lambda node: node.stop(),
                    switch_interval=SWITCH_INTERVAL)


def _node_class():
    from geometry_msgs.msg import PoseStamped
    from msg_defs.msg import EpisodeEvent, JointTorqueCommand
    from msg_defs.srv import ResetEpisode
    from rclpy.node import Node
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState

    from panda_common import raw_cdr, topics
    from panda_common.hot_path import RawTake
    from sim_bridge.lift_sim import LiftBridgeCore

    class LiftBridgeNode(Node):
        def __init__(self) -> None:
            super().__init__("lift_bridge")
            c = self.cfg = SCHEMA.declare(self)
            self.core = LiftBridgeCore(c.scene, c.seed, c.watchdog_period, tuple(c.brake_damping))
            n = self.core.n_arms
            self.lock = threading.Lock()
            self.arm_topics = [{t.name: topics.in_namespace(t, topics.arm_namespace(i)) for t in topics.ARM_TOPICS}
                               for i in range(n)]
            self.pub_joint = [self.create_publisher(JointState, a[topics.JOINT_STATES.name].name,
                                                    topics.qos_for(topics.JOINT_STATES)) for a in self.arm_topics]
            self.pub_pot = self.create_publisher(PoseStamped, topics.POT_POSE.name, topics.qos_for(topics.POT_POSE))
            self.pub_gt = self.create_publisher(PoseStamped, topics.GT_POT_POSE.name,
                                                topics.qos_for(topics.GT_POT_POSE))
            self.pub_clock = self.create_publisher(Clock, topics.CLOCK_TOPIC.name, topics.qos_for(topics.CLOCK_TOPIC))
            self.pub_event = self.create_publisher(EpisodeEvent, topics.EPISODE_EVENTS.name,
                                                   topics.qos_for(topics.EPISODE_EVENTS))
            self._takes = [RawTake(self, JointTorqueCommand, a[topics.TORQUE_COMMAND.name].name,
                                   topics.qos_for(topics.TORQUE_COMMAND), poll=c.take_wait == "poll")
                           for a in self.arm_topics]
            self._decoder = raw_cdr.JointTorqueCommandDecoder()
            self._encoder = raw_cdr.JointStateEncoder(self.core.sim.limits.joint_names)
            self.create_service(ResetEpisode, topics.RESET_SERVICE, self._on_reset)
            self._pot_every = max(1, round(1000.0 / c.pot_pose_rate))
            self._gt_every = max(1, round(1000.0 / c.ground_truth_rate))
            self._clock_every = max(1, round(1000.0 / c.clock_rate))
            self.stale_commands = self.malformed_commands = self.resends = 0
            self._last_publish = time.monotonic()
            self._running = False
            self._thread: threading.Thread | None = None

        # --- life cycle ---------------------------------------------------------
        def start(self) -> None:
            self._running = True
            self._thread = threading.Thread(target=self._lockstep_loop, name="physics", daemon=True)
            self._thread.start()
            with self.lock:
                self._publish_all()
            self.get_logger().info(
                f"lift_bridge up: scene={self.cfg.scene} ({self.core.n_arms} arms, topics under "
                f"{', '.join('/' + topics.arm_namespace(i) for i in range(self.core.n_arms))}) seed={self.cfg.seed} "
                f"lockstep, /pot/pose at {self.cfg.pot_pose_rate:g} Hz")

        def stop(self) -> None:
            self._running = False
            if self._thread is not None:
                self._thread.join(timeout=2.0)
            for take in self._takes:
                take.destroy()
            robots = self.core.robots
            self.get_logger().info(
                f"lift_bridge stopping: {self.core.steps} steps, commands applied "
                f"{[r.commands_applied for r in robots]}, rejected {[r.commands_rejected for r in robots]}, "
                f"watchdog trips {[r.watchdog_trips for r in robots]}, {self.stale_commands} stale, "
                f"{self.malformed_commands} malformed, {self.resends} resends")

        # --- lockstep -------------------------------------------------------------
        def _lockstep_loop(self) -> None:
            wait = self.cfg.lockstep_resend_timeout / 2
            while self._running:
                for arm, take in enumerate(self._takes):
                    if self.core.answered(arm):
                        continue
                    data = take.wait(wait)
                    if data is not None:
                        self._take_command(arm, data)
                with self.lock:
                    if self.core.all_submitted:
                        self._step_and_publish()
                    elif time.monotonic() - self._last_publish >= self.cfg.lockstep_resend_timeout:
                        self.resends += 1
                        self._publish_all(states_only=True)

        def _take_command(self, arm: int, data: bytes) -> None:
            with self.lock:
                try:
                    msg = self._decoder.decode(data)
                except ValueError as error:
                    self.malformed_commands += 1
                    self.get_logger().error(f"arm {arm}: torque command rejected: {error}; not applied "
                                            f"({self.malformed_commands} malformed so far)", throttle_duration_sec=1.0)
                    self._event(arm, "rejected_command", f"malformed: {error}")
                    return
                if msg.sec * 1_000_000_000 + msg.nanosec != self._sim_ns():
                    self.stale_commands += 1  # an answer to a state already stepped past
                    return
                reason = self.core.submit(arm, np.array(msg.effort))
                if reason is not None:
                    self.get_logger().error(f"arm {arm}: rejected torque command seq {msg.seq}: {reason}; the last "
                                            f"valid command is held", throttle_duration_sec=1.0)
                    self._event(arm, "rejected_command", f"seq {msg.seq}: {reason}")

        def _step_and_publish(self) -> None:
            for arm, event in self.core.step():
                log = self.get_logger().error if event.event == "sim_unstable" else self.get_logger().warning
                log(f"arm {arm}: {event.detail}")
                self._event(arm, event.event, event.detail)
            self._publish_all()

        # --- publishing -------------------------------------------------------------
        def _sim_ns(self) -> int:
            return round(self.core.sim.time * 1e9)

        def _pose(self, position: np.ndarray, quat: np.ndarray) -> PoseStamped:
            msg = PoseStamped()
            msg.header.frame_id = topics.WORLD_FRAME
            set_stamp(msg.header.stamp, self._sim_ns())
            p, o = msg.pose.position, msg.pose.orientation
            p.x, p.y, p.z = (float(v) for v in position)
            o.w, o.x, o.y, o.z = (float(v) for v in quat)
            return msg

        def _publish_all(self, states_only: bool = False) -> None:
            # The pot's pose before the joint states: an agent deciding on a state finds its o_c there already
            # (it waits for it otherwise, clas.agent_node).
            steps = self.core.steps
            if steps % self._pot_every == 0:
                self.pub_pot.publish(self._pose(*self.core.sim.pot_pose()))
            if not states_only:
                if steps % self._gt_every == 0:
                    self.pub_gt.publish(self._pose(*self.core.sim.pot_pose()))
            sec, nanosec = divmod(self._sim_ns(), 1_000_000_000)
            for arm, pub in enumerate(self.pub_joint):
                q, qd, tau = self.core.joint_state(arm)
                pub.publish(self._encoder.encode(sec, nanosec, q, qd, tau))
            if steps % self._clock_every == 0:
                self.pub_clock.publish(raw_cdr.encode_clock(sec, nanosec))
            self._last_publish = time.monotonic()

        def _event(self, arm: int, event: str, detail: str) -> None:
            msg = EpisodeEvent()
            set_stamp(msg.header.stamp, self._sim_ns())
            msg.event, msg.task, msg.seed = event, self.cfg.scene, int(self.core.sim.seed)
            msg.detail = f"arm {arm}: {detail}" if arm >= 0 else detail
            self.pub_event.publish(msg)

        # --- reset ----------------------------------------------------------------
        def _on_reset(self, request: ResetEpisode.Request, response: ResetEpisode.Response) -> ResetEpisode.Response:
            with self.lock:
                if request.task not in ("", self.cfg.scene):
                    response.success = False
                    response.message = f"this bridge hosts {self.cfg.scene} only, not {request.task!r}"
                    self.get_logger().error(f"reset refused: {response.message}")
                    return response
                seed = self.core.sim.seed + 1 if request.seed < 0 else int(request.seed)
                self.core.reset(seed)
                response.success = True
                response.message = f"episode {self.cfg.scene} seed {seed}"
                self._event(-1, "reset", response.message)
                self._publish_all()
            return response

    return LiftBridgeNode


if __name__ == "__main__":
    sys.exit(main())
