"""franka_bridge: a real Franka arm (libfranka, through franky) behind sim_bridge's topic contract.

A thin rclpy shell over :class:`franka_bridge.core.FrankaCore`. Towards the graph it is what
``sim_bridge`` is: gravity-free joint torques in on /panda/torque_command, /joint_states out at the
robot's rate, /sim/status, /sim/events and the /sim/reset service; beside that /franka/status
(robot mode, libfranka's control_command_success_rate, the last error) and the
/franka/recover_from_errors service. What the real robot has not, it does not publish: no /clock
(the graph runs on wall time), no camera, no ground truth, no /goal.
"""
from __future__ import annotations

import dataclasses
import sys
import threading
import time
from typing import TYPE_CHECKING

from panda_common.hot_path import SWITCH_INTERVAL
from panda_common.node_runner import run_node
from panda_common.parameters import schema_for

if TYPE_CHECKING:
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

USAGE = schema_for("franka_bridge").usage("""usage: franka_bridge [--help] [--ros-args --params-file franka_bridge/config/franka_bridge.yaml]

A real Franka arm in place of sim_bridge: connects to the robot's FCI at robot_ip with libfranka
(through franky), runs libfranka's torque loop on the gravity-free joint torques of
/panda/torque_command (msg_defs/JointTorqueCommand; checked first: 7 finite values within the arm's
torque limits), publishes /joint_states from every robot state, /sim/status, /sim/events and
/franka/status (diagnostic_msgs/DiagnosticStatus), and serves /sim/reset (msg_defs/ResetEpisode: a
move to the start posture) and /franka/recover_from_errors (std_srvs/Trigger). A torque command
missing for watchdog_period stops the torque loop; so does every libfranka error, which only the
recover service clears.
""")


def main(args: list[str] | None = None) -> int:
    def single_threaded(node: Node) -> SingleThreadedExecutor:
        from rclpy.executors import SingleThreadedExecutor
        return SingleThreadedExecutor()

    return run_node("franka_bridge", USAGE, args, lambda: _node_class()(), executor_for=single_threaded,
                    config_errors=(ValueError, ConnectionError),
                    on_start=lambda node: node.start(), on_exit=lambda node: node.stop(),
                    switch_interval=SWITCH_INTERVAL)


def _node_class():
    """The node class; built on first use so that --help and imports need neither ROS nor franky."""
    from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
    from msg_defs.msg import BridgeStatus, EpisodeEvent, JointTorqueCommand
    from msg_defs.srv import ResetEpisode
    from rclpy.node import Node
    from std_srvs.srv import Trigger

    from franka_bridge.core import Event, FrankaCore, State
    from panda_common import raw_cdr, topics
    from panda_common.hot_path import RawTake, TakeThread
    from panda_common.messages import set_stamp
    from panda_common.robot_models import limits_for

    schema = schema_for("franka_bridge")
    levels = {State.ARMED: DiagnosticStatus.OK, State.TORQUE: DiagnosticStatus.OK,
              State.RESETTING: DiagnosticStatus.WARN, State.HELD: DiagnosticStatus.WARN,
              State.FAULT: DiagnosticStatus.ERROR}

    class FrankaBridgeNode(Node):
        def __init__(self) -> None:
            super().__init__("franka_bridge")
            self.cfg = schema.declare(self)
            c = self.cfg
            self.limits = limits_for(c.robot_model)
            self.core = FrankaCore(c.robot_ip, c.realtime_config, self.limits, c.watchdog_period,
                                   c.start_posture, c.reset_dynamics_factor, c.reset_timeout, c.torque_ramp)
            self.core.connect()
            self.lock = threading.Lock()  # guards the event publisher's rate limit
            self.pub_joint = self._pub(topics.JOINT_STATES)
            self.pub_status = self.create_publisher(BridgeStatus, topics.BRIDGE_STATUS.name,
                                                    topics.qos_for(topics.BRIDGE_STATUS))
            self.pub_franka = self.create_publisher(DiagnosticStatus, topics.FRANKA_STATUS.name,
                                                    topics.qos_for(topics.FRANKA_STATUS))
            self.pub_event = self.create_publisher(EpisodeEvent, topics.EPISODE_EVENTS.name,
                                                   topics.qos_for(topics.EPISODE_EVENTS))
            self._decoder = raw_cdr.JointTorqueCommandDecoder()
            self._encoder = raw_cdr.JointStateEncoder(self.limits.joint_names)
            self.malformed = 0
            self._command_lock = threading.Lock()
            self._commands = TakeThread(
                RawTake(self, JointTorqueCommand, topics.TORQUE_COMMAND.name, topics.qos_for(topics.TORQUE_COMMAND)),
                self._decoder.decode, self._on_command, self._on_malformed, self._command_lock, "commands")
            self.create_service(ResetEpisode, topics.RESET_SERVICE, self._on_reset)
            self.create_service(Trigger, topics.RECOVER_SERVICE, self._on_recover)
            self._event_times: list[float] = []
            self._last_reason, self._last_reason_time = "", 0.0
            self._running = False
            self._threads: list[threading.Thread] = []
            self.published = 0

        def _pub(self, topic: topics.Topic):
            from sensor_msgs.msg import JointState
            return self.create_publisher(JointState, topic.name, topics.qos_for(topic))

        # --- life cycle ---------------------------------------------------------------------
        def start(self) -> None:
            if self.cfg.reset_on_start:
                # Before any joint state goes out: a controller that saw the arm elsewhere would hold
                # that posture, and pull the arm back there after the reset.
                ok, message, events = self.core.reset()
                self._report(events)
                if not ok:
                    raise RuntimeError(f"reset_on_start: {message}")
            self._running = True
            self._commands.start()
            for target, name in ((self._state_loop, "joint_states"), (self._watch_loop, "watch"),
                                 (self._housekeeping_loop, "housekeeping")):
                self._threads.append(threading.Thread(target=target, name=name, daemon=True))
            for thread in self._threads:
                thread.start()
            c = self.cfg
            self.get_logger().info(
                f"franka_bridge up: robot {c.robot_ip} ({c.robot_model} limits, realtime_config={c.realtime_config}), "
                f"watchdog {c.watchdog_period * 1e3:.0f} ms; the first valid torque command starts libfranka's "
                f"torque loop")

        def stop(self) -> None:
            self._commands.stop()
            self.core.close()
            self._running = False
            for thread in self._threads:
                thread.join(timeout=2.0)
            n = self.core.status().counters
            print(f"franka_bridge stopping: {n.states} robot states, {self.published} joint states published, "
                  f"{n.commands_applied} commands applied, {n.commands_rejected} rejected, "
                  f"{self.malformed} malformed, {n.commands_refused} refused, {n.watchdog_trips} watchdog trips, "
                  f"{n.robot_errors} robot errors, {n.resets} resets, {n.recoveries} recoveries", flush=True)

        # --- commands -------------------------------------------------------------------------
        def _on_malformed(self, error: ValueError) -> None:
            self.malformed += 1
            self.core.count_malformed()
            self._log_rejection(f"malformed message: {error}")
            self._report([Event("rejected_command", f"malformed: {error}")])

        def _on_command(self, msg: raw_cdr.JointTorqueCommandFields) -> None:
            reason, events = self.core.submit(msg.effort)
            self._report(events)
            if reason is None:
                return
            self._log_rejection(f"seq {msg.seq}: {reason}")
            if not reason.startswith("refused"):
                self._report([Event("rejected_command", f"seq {msg.seq}: {reason}")])

        def _log_rejection(self, text: str) -> None:
            # Every new kind of fault is logged; a repeated one once a second.
            now = time.monotonic()
            kind = text.split(": ", 1)[-1]
            if kind != self._last_reason or now - self._last_reason_time > 1.0:
                n = self.core.counters
                self.get_logger().error(f"torque command not applied, {text} ({n.commands_rejected} rejected, "
                                        f"{n.commands_refused} refused so far)")
                self._last_reason, self._last_reason_time = kind, now

        # --- the robot's side ---------------------------------------------------------------------
        def _state_loop(self) -> None:
            while self._running:
                sample, events = self.core.read()
                self._report(events)
                if sample is None:
                    # In torque control the state is the control loop's latest: look again half a cycle later
                    # (polling faster took the CPU from a protocol simulator on the same two cores).
                    time.sleep(5e-4)
                    continue
                sec, nanosec = divmod(time.time_ns(), 1_000_000_000)
                self.pub_joint.publish(self._encoder.encode(sec, nanosec, sample.q, sample.dq, sample.tau_j))
                self.published += 1

        def _watch_loop(self) -> None:
            while self._running:
                self._report(self.core.watch(0.05))

        def _housekeeping_loop(self) -> None:
            status_period = 1.0 / self.cfg.status_rate
            report_period = self.cfg.report_period
            now = time.monotonic()
            next_status = now + status_period
            next_report = now + report_period if report_period > 0 else float("inf")
            last_states, last_time = 0, now
            while self._running:
                now = time.monotonic()
                if now >= next_status:
                    self._publish_status()
                    next_status += status_period
                if now >= next_report:
                    s = self.core.status()
                    rate = (s.counters.states - last_states) / (now - last_time)
                    last_states, last_time = s.counters.states, now
                    self.get_logger().info(
                        f"last {report_period:g} s: {rate:.0f} robot states/s, bridge {s.state.value}, robot mode "
                        f"{s.robot_mode}, control_command_success_rate {s.control_command_success_rate:.3f}")
                    next_report += report_period
                time.sleep(max(0.0, min(next_status, next_report) - time.monotonic()))

        def _publish_status(self) -> None:
            s = self.core.status()
            n = s.counters
            stamp_ns = time.time_ns()
            msg = BridgeStatus()
            set_stamp(msg.header.stamp, stamp_ns)
            msg.mode, msg.profile, msg.task = "franka", self.cfg.robot_model, ""
            msg.sim_time = s.robot_time if s.robot_time == s.robot_time else 0.0  # robot time; 0 before a state
            msg.steps = n.states
            msg.commands_applied = n.commands_applied
            msg.commands_rejected = n.commands_rejected
            msg.watchdog_trips = n.watchdog_trips
            msg.braking = s.state != State.TORQUE
            msg.joint_limit_hits = n.joint_limit_hits
            self.pub_status.publish(msg)
            diag = DiagnosticStatus()
            diag.level = levels[s.state]
            diag.name = "franka_bridge"
            diag.message = s.state.value + (f": {s.last_error}" if s.last_error else "")
            diag.hardware_id = self.cfg.robot_ip
            values = {"state": s.state.value, "robot_mode": s.robot_mode,
                      "control_command_success_rate": f"{s.control_command_success_rate:.4f}",
                      "last_error": s.last_error, "robot_time": f"{s.robot_time:.3f}",
                      "robot_model": self.cfg.robot_model, "realtime_config": self.cfg.realtime_config,
                      "joint_states_published": str(self.published), "malformed": str(self.malformed),
                      **{k: str(v) for k, v in dataclasses.asdict(n).items()}}
            diag.values = [KeyValue(key=k, value=v) for k, v in values.items()]
            self.pub_franka.publish(diag)

        # --- events -----------------------------------------------------------------------------
        def _report(self, events: list[Event]) -> None:
            for event in events:
                if event.event == "robot_error":
                    self.get_logger().error(f"libfranka error: {event.detail}")
                elif event.event in ("watchdog_brake", "joint_limit"):
                    self.get_logger().warning(event.detail)
                elif event.event != "rejected_command":
                    self.get_logger().info(event.detail)
                self._event(event)

        def _event(self, event: Event) -> None:
            with self.lock:
                if event.event == "rejected_command":
                    # At most 20 a second, as sim_bridge: a flood of bad commands must not flood the topic.
                    now = time.monotonic()
                    self._event_times = [t for t in self._event_times if now - t < 1.0]
                    if len(self._event_times) >= 20:
                        return
                    self._event_times.append(now)
                msg = EpisodeEvent()
                set_stamp(msg.header.stamp, time.time_ns())
                msg.event, msg.task, msg.seed, msg.detail = event.event, "", -1, event.detail
                self.pub_event.publish(msg)

        # --- services -----------------------------------------------------------------------------
        def _on_reset(self, request: ResetEpisode.Request, response: ResetEpisode.Response) -> ResetEpisode.Response:
            if request.task:
                response.success = False
                response.message = f"a real robot has no scenes: task must be empty, got {request.task!r}"
                self.get_logger().error(f"reset refused: {response.message}")
                return response
            ok, message, events = self.core.reset()
            self._report(events)
            response.success, response.message = ok, message
            if not ok:
                self.get_logger().error(f"reset failed: {message}")
            return response

        def _on_recover(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
            ok, message, events = self.core.recover()
            self._report(events)
            response.success, response.message = ok, message
            if not ok:
                self.get_logger().error(f"recover_from_errors: {message}")
            return response

    return FrankaBridgeNode


if __name__ == "__main__":
    sys.exit(main())
