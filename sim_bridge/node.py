"""sim_bridge: the MuJoCo Panda as a 1 kHz torque-controlled ROS 2 node (a thin shell over BridgeCore).

Topics and QoS come from panda_common.topics; the simulation, the robot-side
command handling and the camera model are ROS-free modules.
"""
from __future__ import annotations

import dataclasses
import math
import queue
import sys
import threading
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from panda_common.messages import set_stamp
from panda_common.hot_path import SWITCH_INTERVAL
from panda_common.node_runner import run_node
from panda_common.parameters import schema_for

if TYPE_CHECKING:
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

USAGE = schema_for("sim_bridge").usage("""usage: sim_bridge [--help] [--ros-args --params-file sim_bridge/config/sim_bridge.yaml]

The MuJoCo Panda standing in for the real robot: takes gravity-free joint
torques on /panda/torque_command (msg_defs/JointTorqueCommand) and publishes
/joint_states every 1 ms physics step, /clock, camera images and info,
evaluation-only ground truth under /sim/ground_truth, /goal, /sim/status and
/sim/events; serves /sim/reset (msg_defs/ResetEpisode).
""")


@dataclass
class _Snapshot:
    """What the render thread needs of one instant: taken on the 1 kHz path in microseconds."""
    stamp_ns: int
    model: object
    qpos: np.ndarray
    mocap_pos: np.ndarray
    mocap_quat: np.ndarray
    model_version: int = 0


def main(args: list[str] | None = None) -> int:
    def single_threaded(node: Node) -> SingleThreadedExecutor:
        # Not rclpy.experimental.EventsExecutor: with the rclpy of these wheels its
        # spin() starves the node's other Python threads (camera, realtime loop)
        # and it runs no timers.
        from rclpy.executors import SingleThreadedExecutor
        return SingleThreadedExecutor()

    # The node's threads start once it spins and stop before it is destroyed, so none
    # publishes into a dead context.
    return run_node("sim_bridge", USAGE, args, lambda: _node_class()(), executor_for=single_threaded,
                    on_start=lambda node: node.start(), on_exit=lambda node: node.stop(),
                    switch_interval=SWITCH_INTERVAL)


def _node_class():
    """The node class; built on first use so that --help and imports need no ROS."""
    import mujoco
    from geometry_msgs.msg import PointStamped, PoseStamped
    from msg_defs.msg import BridgeStatus, EpisodeEvent, JointTorqueCommand
    from msg_defs.srv import ResetEpisode
    from rclpy.node import Node
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import CameraInfo, Image, JointState

    from panda_common import raw_cdr, topics
    from panda_common.hot_path import RawTake
    from sim_bridge.bridge_config import SCHEMA, BridgeConfig
    from sim_bridge.bridge_core import BridgeCore
    from sim_bridge.pacing import Pacer
    from sim_bridge.camera import frame_due, intrinsics
    from sim_bridge.scenes import CAMERA

    class SimBridgeNode(Node):
        def __init__(self) -> None:
            super().__init__("sim_bridge")
            self.cfg = self._read_parameters()
            c = self.cfg
            self.core = BridgeCore(c.task, c.profile, c.seed, c.n_obstacles, c.watchdog_period,
                                   tuple(c.brake_damping), robot_model=c.robot_model,
                                   obstacle_layout=c.obstacle_layout, obstacle_shapes=tuple(c.obstacle_shapes))
            self.lock = threading.Lock()  # the core is shared by callbacks and the realtime loop
            self.pub_joint = self._pub(JointState, topics.JOINT_STATES)
            self.pub_clock = self._pub(Clock, topics.CLOCK_TOPIC)
            self.pub_image = self._pub(Image, topics.CAMERA_IMAGE)
            self.pub_info = self._pub(CameraInfo, topics.CAMERA_INFO)
            self.pub_ee = self._pub(PoseStamped, topics.GT_EE_POSE)
            self.pub_object = self._pub(PoseStamped, topics.GT_OBJECT_POSE)
            self.pub_goal = self._pub(PointStamped, topics.GOAL)
            self.pub_status = self._pub(BridgeStatus, topics.BRIDGE_STATUS)
            self.pub_event = self._pub(EpisodeEvent, topics.EPISODE_EVENTS)
            # The 1 kHz path is raw: commands taken as CDR bytes by the physics thread alone
            # (panda_common.hot_path), joint states and /clock published pre-serialized.
            self._command_take = RawTake(self, JointTorqueCommand, topics.TORQUE_COMMAND.name,
                                         topics.qos_for(topics.TORQUE_COMMAND), poll=c.take_wait == "poll")
            self._command_decoder = raw_cdr.JointTorqueCommandDecoder()
            self._joint_encoder = raw_cdr.JointStateEncoder(self.core.sim.limits.joint_names)
            self.malformed_commands = 0
            self.create_service(ResetEpisode, topics.RESET_SERVICE, self._on_reset)
            self._gt_every = max(1, round(1000.0 / c.ground_truth_rate))
            self._clock_every = max(1, round(1000.0 / c.clock_rate))
            self._camera_on = c.camera_rate > 0
            self._last_publish = time.monotonic()
            self._commands_seen = 0
            self._event_times: list[float] = []
            self._events_suppressed = 0
            self.frames_dropped = 0
            self.stale_commands = 0
            self._last_reason, self._last_reason_time = "", 0.0
            self._running = False
            self._frames: queue.Queue = queue.Queue(maxsize=1)
            self._threads: list[threading.Thread] = []

        # --- parameters ---------------------------------------------------------
        def _read_parameters(self) -> BridgeConfig:
            return BridgeConfig(**dataclasses.asdict(SCHEMA.declare(self)))

        def _pub(self, msg_type: type, topic: topics.Topic):
            return self.create_publisher(msg_type, topic.name, topics.qos_for(topic))

        # --- life cycle ---------------------------------------------------------
        def start(self) -> None:
            self._running = True
            if self._camera_on:
                self._threads.append(threading.Thread(target=self._render_loop, name="camera", daemon=True))
            loop = self._realtime_loop if self.cfg.mode == "realtime" else self._lockstep_loop
            self._threads.append(threading.Thread(target=loop, name="physics", daemon=True))
            # Periodic work runs in a thread of its own, never behind a burst of commands.
            self._threads.append(threading.Thread(target=self._housekeeping_loop, name="housekeeping",
                                                  daemon=True))
            for thread in self._threads:
                thread.start()
            with self.lock:
                self._publish_goal()
                self._publish_state()
                if self._camera_on:
                    self._snapshot()  # frame 0 of the first episode
            self.get_logger().info(
                f"sim_bridge up: robot={self.cfg.robot_model} task={self.cfg.task} profile={self.cfg.profile} "
                f"mode={self.cfg.mode} "
                f"seed={self.cfg.seed} camera={self.cfg.camera_rate:g} Hz "
                f"{self.cfg.image_width}x{self.cfg.image_height}")

        def stop(self) -> None:
            self._running = False
            for thread in self._threads:
                thread.join(timeout=2.0)
            self._command_take.destroy()
            c = self.core.counters
            self.get_logger().info(
                f"sim_bridge stopping: {c.steps} steps, {self.core.robot.commands_applied} commands applied, "
                f"{self.core.robot.commands_rejected} rejected, {c.commands_late} late, "
                f"{c.steps_missed} steps missed, {self.core.robot.watchdog_trips} watchdog trips, "
                f"{self.stale_commands} stale lockstep commands dropped, {self.malformed_commands} malformed, "
                f"{self.frames_dropped} camera frames dropped")

        # --- commands and stepping ----------------------------------------------
        def _take_command(self, data: bytes) -> None:
            try:
                msg = self._command_decoder.decode(data)
            except ValueError as error:
                with self.lock:
                    self.malformed_commands += 1
                    self.get_logger().error(f"torque command rejected: {error}; not applied, the last valid "
                                            f"command is held ({self.malformed_commands} malformed so far)",
                                            throttle_duration_sec=1.0)
                    self._event("rejected_command", f"malformed: {error}")
                return
            with self.lock:
                self._on_command(msg)

        def _on_command(self, msg: raw_cdr.JointTorqueCommandFields) -> None:
            self._commands_seen += 1
            if self.cfg.mode == "lockstep" and self.cfg.lockstep_require_stamp:
                if msg.sec * 1_000_000_000 + msg.nanosec != self._sim_ns():
                    # An answer to a state already stepped past (e.g. a republished one).
                    self.stale_commands += 1
                    return
            reason = self.core.submit(np.array(msg.effort))
            if reason is not None:
                now = time.monotonic()
                # Every new kind of fault is logged; a repeated one once a second.
                if reason != self._last_reason or now - self._last_reason_time > 1.0:
                    self.get_logger().error(f"rejected torque command seq {msg.seq}: {reason}; "
                                            f"not applied, the last valid command is held "
                                            f"({self.core.robot.commands_rejected} rejected so far)")
                    self._last_reason, self._last_reason_time = reason, now
                self._event("rejected_command", f"seq {msg.seq}: {reason}")
            if self.cfg.mode == "lockstep":
                self._step_and_publish(count_held_as_late=False)

        def _step_and_publish(self, count_held_as_late: bool = True) -> None:
            for event in self.core.step(count_held_as_late):
                if event.event == "sim_unstable":
                    self.get_logger().error(event.detail)
                elif event.event in ("watchdog_brake", "joint_limit", "obstacle_collision"):
                    self.get_logger().warning(event.detail)
                else:
                    self.get_logger().info(event.detail)
                self._event(event.event, event.detail)
            self._publish_state()
            steps = self.core.counters.steps
            if steps % self._gt_every == 0:
                self._publish_ground_truth()
            # On the episode's sim-time grid, as PandaObstacle-v0 takes its images (sim_bridge.camera).
            if self._camera_on and frame_due(round(self.core.sim.time * 1000.0), self.cfg.camera_rate):
                self._snapshot()

        def _housekeeping_loop(self) -> None:
            status_period, goal_period = 1.0 / self.cfg.status_rate, 1.0
            report_period = self.cfg.report_period if self.cfg.mode == "realtime" else 0.0
            now = time.monotonic()
            next_status, next_goal = now + status_period, now + goal_period
            next_report = now + report_period if report_period > 0 else math.inf
            last = self._interval_counters()
            while self._running:
                now = time.monotonic()
                if now >= next_status:
                    self._publish_status()
                    next_status += status_period
                if now >= next_goal:
                    with self.lock:
                        self._publish_goal()
                    next_goal += goal_period
                if now >= next_report:
                    current = self._interval_counters()
                    steps, missed, stale = (a - b for a, b in zip(current, last))
                    last = current
                    self.get_logger().info(
                        f"last {report_period:g} s: {steps} steps run ({steps / report_period:.0f} Hz), "
                        f"{missed} late, {stale} on a stale command ({100.0 * stale / max(steps, 1):.2f} %)")
                    next_report += report_period
                wake = min(next_status, next_goal, next_report)
                time.sleep(max(0.0, wake - time.monotonic()))

        def _interval_counters(self) -> tuple[int, int, int]:
            c = self.core.counters
            return c.steps, c.steps_missed, c.commands_late

        def _lockstep_loop(self) -> None:
            # One step per command, taken here as it comes; without one for the resend timeout
            # the same state goes out again (a lost state or command must not stall lockstep).
            wait = self.cfg.lockstep_resend_timeout / 2
            while self._running:
                data = self._command_take.wait(wait)
                if data is not None:
                    self._take_command(data)
                self._lockstep_resend()

        def _lockstep_resend(self) -> None:
            # A lost state or command must not stall lockstep: the same state again.
            if time.monotonic() - self._last_publish < self.cfg.lockstep_resend_timeout:
                return
            with self.lock:
                if self._commands_seen:
                    self.core.counters.commands_late += 1
                self._publish_state()

        def _realtime_loop(self) -> None:
            # A step every 1 ms of wall time, on the freshest command taken by then. Between steps
            # the thread waits on the command subscription alone (no executor; polling with
            # take_wait: poll), so a command answering the last state is applied at the very next step.
            pacer = Pacer(time.monotonic())
            while self._running:
                while True:
                    remaining = pacer.due - time.monotonic()
                    if remaining <= 0.0:
                        break
                    data = self._command_take.wait(remaining)
                    if data is not None:
                        self._take_command(data)
                with self.lock:
                    pacer.started(time.monotonic())
                    self.core.counters.steps_missed = pacer.late + pacer.skipped
                    self._step_and_publish()

        # --- publishing ---------------------------------------------------------
        def _sim_ns(self) -> int:
            return round(self.core.sim.time * 1e9)

        def _publish_state(self) -> None:
            sec, nanosec = divmod(self._sim_ns(), 1_000_000_000)
            q, qd, tau = self.core.joint_state()
            self.pub_joint.publish(self._joint_encoder.encode(sec, nanosec, q, qd, tau))
            if self.core.counters.steps % self._clock_every == 0 or self.core.sim.time == 0.0:
                self.pub_clock.publish(raw_cdr.encode_clock(sec, nanosec))
            self._last_publish = time.monotonic()

        def _publish_ground_truth(self) -> None:
            ns = self._sim_ns()
            sim = self.core.sim
            pose = PoseStamped()
            pose.header.frame_id = topics.WORLD_FRAME
            set_stamp(pose.header.stamp, ns)
            quat = np.zeros(4)
            mujoco.mju_mat2Quat(quat, sim.tcp_rotation().reshape(-1))
            self._fill_pose(pose, sim.tcp_position(), quat)
            self.pub_ee.publish(pose)
            if sim.task == "push":
                position, quat = sim.box_pose()
                box = PoseStamped()
                box.header = pose.header
                self._fill_pose(box, position, quat)
                self.pub_object.publish(box)

        @staticmethod
        def _fill_pose(msg: PoseStamped, position: np.ndarray, quat_wxyz: np.ndarray) -> None:
            p, o = msg.pose.position, msg.pose.orientation
            p.x, p.y, p.z = (float(v) for v in position)
            o.w, o.x, o.y, o.z = (float(v) for v in quat_wxyz)

        def _publish_goal(self) -> None:
            msg = PointStamped()
            msg.header.frame_id = topics.WORLD_FRAME
            set_stamp(msg.header.stamp, self._sim_ns())
            msg.point.x, msg.point.y, msg.point.z = (float(v) for v in self.core.sim.goal)
            self.pub_goal.publish(msg)

        def _publish_status(self) -> None:
            with self.lock:
                core, robot = self.core, self.core.robot
                msg = BridgeStatus()
                set_stamp(msg.header.stamp, self._sim_ns())
                msg.mode, msg.profile, msg.task = self.cfg.mode, self.cfg.profile, core.task
                msg.sim_time = core.sim.time
                msg.steps = core.counters.steps
                msg.commands_applied = robot.commands_applied
                msg.commands_rejected = robot.commands_rejected
                msg.commands_late = core.counters.commands_late
                msg.steps_missed = core.counters.steps_missed
                msg.watchdog_trips = robot.watchdog_trips
                msg.braking = robot.braking
                msg.joint_limit_hits = robot.joint_limit_hits
            self.pub_status.publish(msg)

        def _event(self, event: str, detail: str) -> None:
            if event == "rejected_command":
                # At most 20 a second: a flood of bad commands must not flood /sim/events
                # (nor crowd out the watchdog and reset events, which always go out).
                now = time.monotonic()
                self._event_times = [t for t in self._event_times if now - t < 1.0]
                if len(self._event_times) >= 20:
                    self._events_suppressed += 1
                    return
                self._event_times.append(now)
            msg = EpisodeEvent()
            set_stamp(msg.header.stamp, self._sim_ns())
            msg.event, msg.task, msg.seed = event, self.core.task, int(self.core.sim.episode.seed)
            msg.detail = detail
            self.pub_event.publish(msg)

        # --- reset ----------------------------------------------------------------
        def _on_reset(self, request: ResetEpisode.Request, response: ResetEpisode.Response) -> ResetEpisode.Response:
            with self.lock:
                seed = None if request.seed < 0 else int(request.seed)
                try:
                    episode = self.core.reset(request.task, seed)
                except ValueError as exc:
                    response.success = False
                    response.message = str(exc)
                    self.get_logger().error(f"reset refused: {exc}")
                    return response
                self.cfg.task = episode.task
                response.success = True
                response.message = f"episode {episode.task} seed {episode.seed}"
                response.goal.x, response.goal.y, response.goal.z = (float(v) for v in episode.goal)
                self._event("reset", response.message)
                self._publish_goal()
                self._publish_state()
                if self._camera_on:
                    self._snapshot()
            return response

        # --- camera ---------------------------------------------------------------
        def _snapshot(self) -> None:
            sim = self.core.sim
            snap = _Snapshot(self._sim_ns(), sim.model, sim.data.qpos.copy(), sim.data.mocap_pos.copy(),
                             sim.data.mocap_quat.copy(), sim.model_version)
            if self.cfg.mode == "lockstep":
                # Sim time waits for the camera as for any other node: every frame is rendered,
                # so a lockstep run's images do not depend on the machine's load.
                while self._running:
                    try:
                        self._frames.put(snap, timeout=0.1)
                        return
                    except queue.Full:
                        continue
                self.frames_dropped += 1
                return
            try:
                self._frames.put_nowait(snap)
            except queue.Full:
                self.frames_dropped += 1

        def _render_loop(self) -> None:
            # Frames are rendered in a process of their own (sim_bridge.render_process): the Python
            # around a render holds the GIL for milliseconds, which a camera thread here took from
            # the 1 kHz physics thread. This thread hands over snapshots and publishes the images.
            from sim_bridge.render_process import RenderProcess

            w, h = self.cfg.image_width, self.cfg.image_height
            info = CameraInfo()
            info.header.frame_id = topics.CAMERA_FRAME
            info.width, info.height, info.distortion_model = w, h, "plumb_bob"
            info.d = [0.0] * 5
            info.r = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
            image = Image()
            image.header.frame_id = topics.CAMERA_FRAME
            image.width, image.height, image.encoding, image.step = w, h, "rgb8", 3 * w
            renderer = RenderProcess(w, h)
            model = None
            try:
                while self._running:
                    try:
                        snap = self._frames.get(timeout=0.1)
                    except queue.Empty:
                        continue
                    if snap.model is not model:
                        model = snap.model
                        k = intrinsics(model, w, h, CAMERA)
                        info.k = [float(v) for v in k.reshape(-1)]
                        info.p = [k[0, 0], 0.0, k[0, 2], 0.0, 0.0, k[1, 1], k[1, 2], 0.0, 0.0, 0.0, 1.0, 0.0]
                    renderer.render(snap.model, snap.stamp_ns, snap.qpos, snap.mocap_pos, snap.mocap_quat,
                                    snap.model_version)
                    frame = None
                    while self._running and frame is None:
                        frame = renderer.frame(0.1)
                        if frame is None and not renderer.alive:
                            self.get_logger().error("the camera's render process died: no more images")
                            return
                    if frame is None:
                        break
                    set_stamp(image.header.stamp, frame.stamp_ns)
                    info.header.stamp = image.header.stamp
                    image.data = frame.pixels
                    self.pub_image.publish(image)
                    self.pub_info.publish(info)
            finally:
                renderer.close()

    return SimBridgeNode


if __name__ == "__main__":
    sys.exit(main())
