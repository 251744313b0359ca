"""franka_bridge against a libfranka-protocol simulator: franky-sim's MuJoCo FR3 on loopback, a real process,
spoken to by the real libfranka (franky) in the bridge process; the test drives the bridge at the topic level.

franky-sim answers libfranka's TCP commands and streams robot states over UDP at up to 1 kHz (its loop is
Python, paced by wall time: on a loaded host it runs slower, and the robot's clock with it). It simulates no
reflexes and always reports a control_command_success_rate of 1.0; the libfranka error here is a real one of
another kind: the server stops answering (SIGSTOP) and libfranka's control loop fails on it.
"""
from __future__ import annotations

import math
import os
import random
import signal
import sys
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest

try:
    import franky  # noqa: F401  (pinned requirements: a missing one is a failure, not a skip)
    import franky_sim
except ImportError as error:  # pragma: no cover - the environment is broken
    raise ImportError(f"franky-control and franky-sim are pinned in requirements.txt: {error}") from error

from panda_common import fr3_limits, panda_limits
from panda_common.robot_models import MODELS, fr3_urdf_path, limits_for
from ros_processes import ROOT, process, python_script, wait_for_discovery, wait_until

FR3_NAMES = tuple(f"fr3_joint{i}" for i in range(1, 8))


# --- the model and the command check (no robot) -----------------------------------------------------
@pytest.mark.unit
def test_fr3_limits_are_libfrankas_table_inside_the_urdfs_ranges():
    import pinocchio as pin

    fr3 = limits_for("fr3")
    assert fr3.joint_names == FR3_NAMES and set(MODELS) == {"fr3", "panda"}
    # Spot values of the FR3 table (they differ from the Panda's).
    assert fr3.q_max[3] == -0.1518 and fr3.q_min[5] == 0.5445 and fr3.qd_max[4] == 5.26
    assert np.array_equal(limits_for("panda").q_max, panda_limits.Q_MAX)
    model = pin.buildModelFromUrdf(str(fr3_urdf_path()))
    assert model.nq == 7
    # The FCI's table lies inside the URDF's mechanical ranges; the start posture inside the table.
    assert np.all(fr3.q_min >= model.lowerPositionLimit) and np.all(fr3.q_max <= model.upperPositionLimit)
    assert np.allclose(model.effortLimit, fr3_limits.TAU_MAX) and np.allclose(model.velocityLimit, fr3.qd_max)
    assert np.all((fr3.q_neutral > fr3.q_min) & (fr3.q_neutral < fr3.q_max))
    # franky-sim's MuJoCo FR3 (from mujoco_menagerie) has the same table as its joint ranges.
    import xml.etree.ElementTree as ET
    joints = {j.get("name"): j for j in ET.parse(Path(franky_sim.__file__).parent / "assets" / "fr3.xml").iter("joint")}
    ranges = np.array([[float(v) for v in joints[name].get("range").split()] for name in FR3_NAMES])
    assert np.allclose(ranges[:, 0], fr3.q_min) and np.allclose(ranges[:, 1], fr3.q_max)
    # The shipped file is franky-sim's model of the arm, unchanged.
    shipped = Path(franky_sim.__file__).parent / "assets" / "fr3_clean.urdf"
    assert fr3_urdf_path().read_text() == shipped.read_text()
    with pytest.raises(ValueError, match="unknown robot model 'ur5'"):
        limits_for("ur5")


@pytest.mark.unit
def test_check_torque_rejects_what_libfranka_must_not_see():
    from franka_bridge.core import FrankaCore, check_torque

    fr3 = limits_for("fr3")
    tau, reason = check_torque([1.0, -2.0, 3.0, -4.0, 0.5, -0.5, 0.25], fr3)
    assert reason is None and tau.shape == (7,)
    for effort, why in (([math.nan] + [0.0] * 6, "non-finite torque (NaN/Inf) for fr3_joint1"),
                        ([0.0] * 6, "expected 7 joint torques, got 6"),
                        ([0.0] * 6 + [math.inf], "non-finite torque (NaN/Inf) for fr3_joint7"),
                        ([0.0, 87.5, 0, 0, 0, 0, 0], "over the fr3 torque limits: fr3_joint2 +87.50 N m (limit 87)"),
                        ([0, 0, 0, 0, -12.01, 0, 0], "fr3_joint5 -12.01 N m (limit 12)"),
                        (["a"] * 7, "not numeric")):
        tau, reason = check_torque(effort, fr3)
        assert tau is None and why in reason, (effort, reason)
    # The boundary itself is allowed.
    assert check_torque(fr3_limits.TAU_MAX, fr3)[1] is None
    # A start posture outside the arm's limits is refused before any connection is tried.
    with pytest.raises(ValueError, match="fr3_joint6 \\+0.0000 rad not in"):
        FrankaCore("127.0.0.1", "ignore", fr3, 0.02, [0.0, -0.7, 0.0, -2.3, 0.0, 0.0, 0.7])
    with pytest.raises(ValueError, match="realtime_config"):
        FrankaCore("127.0.0.1", "sometimes", fr3, 0.02, fr3.q_neutral)


# --- the protocol simulator and the node --------------------------------------------------------------
def _env() -> dict[str, str]:
    # franka_bridge runs from this checkout (python -m), ahead of what the ROS environment puts on the path.
    return {"PYTHONPATH": os.pathsep.join(p for p in (str(ROOT), os.environ.get("PYTHONPATH", "")) if p)}


def _address() -> str:
    # libfranka's ports are fixed (1337 and the gripper's): a loopback address of its own per test, so that
    # parallel runs and a lingering server of an earlier test do not collide.
    r = random.SystemRandom()
    return f"127.{r.randint(100, 250)}.{r.randint(1, 250)}.{r.randint(1, 250)}"


class Robot:
    """The franky-sim server process (the robot) and the franka_bridge process, with their logs."""

    def __init__(self, tmp_path: Path) -> None:
        self.address = _address()
        self.sim_log = tmp_path / "franky_sim.log"
        self.bridge_log = tmp_path / "franka_bridge.log"

    @contextmanager
    def sim(self):
        with process([sys.executable, "-u", "-m", "franky_sim.run_server", "--simulator", "mujoco",
                      "--hostname", self.address], self.sim_log) as proc:
            try:
                yield proc
            finally:
                # franky-sim's loop does not end on SIGINT (process()'s first try); SIGTERM ends it at once.
                if proc.poll() is None:
                    proc.terminate()
                    proc.wait(timeout=10)

    def wait_for_sim(self) -> None:
        assert wait_until(lambda: self.sim_log.is_file() and "Connect to the server using" in self.sim_log.read_text(),
                          60), self.sim_log.read_text() if self.sim_log.is_file() else "no franky-sim log"

    def bridge(self, **params):
        args = [sys.executable, "-m", "franka_bridge.node", "--ros-args", "-p", f"robot_ip:={self.address}",
                "-p", "realtime_config:=ignore"]
        for key, value in params.items():
            args += ["-p", f"{key}:={value}"]
        return process(args, self.bridge_log, env=_env())

    def logs(self) -> str:
        return "\n".join(f"--- {p.name}\n{p.read_text()}" for p in (self.sim_log, self.bridge_log) if p.is_file())


class Observer:
    """The graph's side: torque commands out (or from a separate process), every bridge topic in, both services."""

    def __init__(self, rclpy) -> None:
        from diagnostic_msgs.msg import DiagnosticStatus
        from msg_defs.msg import BridgeStatus, EpisodeEvent, JointTorqueCommand
        from msg_defs.srv import ResetEpisode
        from rclpy.executors import SingleThreadedExecutor
        from sensor_msgs.msg import JointState
        from std_srvs.srv import Trigger

        from panda_common import topics

        self.node = rclpy.create_node(f"franka_bridge_test_{time.monotonic_ns()}")
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self.states: list[tuple[float, tuple, np.ndarray, np.ndarray]] = []
        self.events: list = []
        self.status = None
        self.franka = None
        self.pub = self.node.create_publisher(JointTorqueCommand, topics.TORQUE_COMMAND.name,
                                              topics.qos_for(topics.TORQUE_COMMAND))
        self.endpoints = [
            self.node.create_subscription(JointState, topics.JOINT_STATES.name, self._on_state,
                                          topics.qos_for(topics.JOINT_STATES)),
            self.node.create_subscription(EpisodeEvent, topics.EPISODE_EVENTS.name, self.events.append,
                                          topics.qos_for(topics.EPISODE_EVENTS)),
            self.node.create_subscription(BridgeStatus, topics.BRIDGE_STATUS.name,
                                          lambda m: setattr(self, "status", m), topics.qos_for(topics.BRIDGE_STATUS)),
            self.node.create_subscription(DiagnosticStatus, topics.FRANKA_STATUS.name, self._on_franka,
                                          topics.qos_for(topics.FRANKA_STATUS)),
        ]
        self.reset_client = self.node.create_client(ResetEpisode, topics.RESET_SERVICE)
        self.recover_client = self.node.create_client(Trigger, topics.RECOVER_SERVICE)
        self.command = None  # state -> torques: answered on every joint state while set
        self._msg_type = JointTorqueCommand
        self._reset_type, self._trigger_type = ResetEpisode, Trigger

    def _on_state(self, msg) -> None:
        self.states.append((time.monotonic(), tuple(msg.name), np.array(msg.position), np.array(msg.velocity)))
        if self.command is not None:
            self.send(self.command(self.states[-1]))

    def _on_franka(self, msg) -> None:
        level = msg.level  # a byte field: bytes of length 1 in Python
        self.franka = {kv.key: kv.value for kv in msg.values} | {
            "level": level[0] if isinstance(level, bytes) else int(level), "message": msg.message}

    def send(self, effort) -> None:
        msg = self._msg_type()
        msg.effort = [float(v) for v in effort]
        self.pub.publish(msg)

    def discover(self, robot: Robot) -> None:
        wait_for_discovery(self.endpoints, 60.0, robot.bridge_log)

    def spin_until(self, predicate, timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline and not predicate():
            self.executor.spin_once(timeout_sec=0.005)
        return bool(predicate())

    def spin_for(self, seconds: float) -> None:
        self.spin_until(lambda: False, seconds)

    def named(self, name: str) -> list:
        return [e for e in self.events if e.event == name]

    def value(self, key: str) -> str | None:
        return None if self.franka is None else self.franka.get(key)

    def call(self, client, request, timeout: float = 60.0):
        assert client.wait_for_service(timeout_sec=10)
        future = client.call_async(request)
        assert self.spin_until(future.done, timeout), "no answer from the service"
        return future.result()

    def reset(self):
        return self.call(self.reset_client, self._reset_type.Request(task="", seed=-1))

    def recover(self):
        return self.call(self.recover_client, self._trigger_type.Request())

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()


@pytest.fixture
def rclpy_context():
    import rclpy
    rclpy.init()
    yield rclpy
    rclpy.try_shutdown()


def _hold_joint7(target: float):
    """A PD torque on joint 7 alone (gravity-free; the robot adds g(q)), zero on the others."""
    def command(state):
        _, _, q, dq = state
        tau = np.zeros(7)
        tau[6] = float(np.clip(4.0 * (target - q[6]) - 0.4 * dq[6], -2.0, 2.0))
        return tau
    return command


@pytest.mark.component
def test_joint_states_flow_a_torque_moves_the_arm_and_bad_torques_never_reach_libfranka(tmp_path, rclpy_context):
    robot = Robot(tmp_path)
    with robot.sim():
        robot.wait_for_sim()
        # A generous watchdog: this test's commands come from its own Python executor on a shared host.
        with robot.bridge(report_period=1.0, watchdog_period=0.25) as bridge:
            obs = Observer(rclpy_context)
            obs.discover(robot)
            assert obs.spin_until(lambda: len(obs.states) > 200 and obs.franka is not None, 30), robot.logs()
            assert obs.states[-1][1] == FR3_NAMES
            # Armed, not in torque control yet: the robot's mode is Idle and its state streams all the same.
            assert obs.value("state") == "armed" and obs.value("robot_mode") == "Idle"
            # Invalid commands: rejected and reported, libfranka's torque loop never starts.
            for effort in ([math.nan] + [0.0] * 6, [0.0] * 6, [0.0, 0.0, 0.0, 100.0, 0.0, 0.0, 0.0]):
                obs.send(effort)
                obs.spin_for(0.05)
            obs.pub.publish(b"\x00\x01\x00\x00" + b"\xff" * 40)  # bytes that are no JointTorqueCommand
            assert obs.spin_until(lambda: len(obs.named("rejected_command")) == 4
                                  and obs.value("commands_rejected") == "4", 10), (obs.events, obs.franka, robot.logs())
            details = " | ".join(e.detail for e in obs.named("rejected_command"))
            assert "non-finite" in details and "expected 7 joint torques" in details
            assert "over the fr3 torque limits: fr3_joint4 +100.00" in details and "malformed" in details
            assert obs.value("torque_starts") == "0" and obs.value("robot_mode") == "Idle"
            assert obs.status.commands_rejected == 4 and obs.status.commands_applied == 0 and obs.status.braking
            # A torque on joint 7, answered on every joint state: the loop starts and the arm follows.
            q7 = obs.states[-1][2][6]
            obs.command = _hold_joint7(q7 + 0.4)
            assert obs.spin_until(lambda: obs.named("torque_start"), 10), robot.logs()
            assert obs.spin_until(lambda: abs(obs.states[-1][2][6] - (q7 + 0.4)) < 0.1, 20), \
                (obs.states[-1][2], robot.logs())
            assert obs.spin_until(lambda: obs.value("robot_mode") == "Move" and obs.value("state") == "torque", 5)
            assert float(obs.value("control_command_success_rate")) > 0.0
            # An over-limit command in torque control: rejected, the last valid one stays in force. The command
            # topic keeps the latest sample only (a controller's newest command wins), so one over-limit message
            # followed at once by a valid one may never be taken; the test answers the next 50 joint states
            # (~50 ms, well inside the 250 ms watchdog) with it, then holds again.
            hold, over = _hold_joint7(q7 + 0.4), [0.0] * 6 + [12.5]
            answered = []

            def over_limit_then_hold(state):
                answered.append(state)
                return over if len(answered) <= 50 else hold(state)

            obs.command = over_limit_then_hold
            assert obs.spin_until(lambda: len(obs.named("rejected_command")) > 4, 5), (obs.events, robot.logs())
            assert "over the fr3 torque limits: fr3_joint7 +12.50" in obs.named("rejected_command")[4].detail
            assert obs.spin_until(lambda: len(answered) > 50, 5)
            # A constant push on joint 7 takes it to its upper limit (3.0159 rad): reported once.
            obs.command = lambda state: [0.0] * 6 + [1.0]
            assert obs.spin_until(lambda: obs.named("joint_limit"), 20), (obs.states[-1][2], robot.logs())
            assert obs.named("joint_limit")[0].detail.startswith("fr3_joint7 at its upper limit (+3.01")
            assert obs.spin_until(lambda: obs.status.joint_limit_hits == 1, 5)
            obs.command = _hold_joint7(q7 + 0.4)
            assert obs.spin_until(lambda: abs(obs.states[-1][2][6] - (q7 + 0.4)) < 0.1, 20)
            assert len(obs.named("joint_limit")) == 1
            # Rate: joint states as often as the robot sends states (franky-sim: up to 1 kHz of wall time).
            n0, t0, s0 = len(obs.states), time.monotonic(), int(obs.value("states"))
            obs.spin_for(3.0)
            n1, t1, s1 = len(obs.states), time.monotonic(), int(obs.value("states"))
            rate, robot_rate = (n1 - n0) / (t1 - t0), (s1 - s0) / (t1 - t0)
            print(f"joint states received {rate:.0f}/s, robot states read by the bridge {robot_rate:.0f}/s, "
                  f"success rate {obs.value('control_command_success_rate')}")
            assert robot_rate > 100 and rate > 0.5 * robot_rate, (rate, robot_rate)
            assert obs.value("watchdog_trips") == "0" and obs.value("robot_errors") == "0"
            assert bridge.poll() is None
            obs.close()
    text = robot.bridge_log.read_text()
    assert "torque command not applied" in text and "robot states/s" in text


@pytest.mark.component
def test_a_killed_command_source_trips_the_watchdog_and_only_a_reset_rearms(tmp_path, rclpy_context):
    robot = Robot(tmp_path)
    source = python_script(
        "import time, rclpy\n"
        "from msg_defs.msg import JointTorqueCommand\n"
        "from panda_common import topics\n"
        "rclpy.init(); node = rclpy.create_node('killed_controller')\n"
        "pub = node.create_publisher(JointTorqueCommand, topics.TORQUE_COMMAND.name, "
        "topics.qos_for(topics.TORQUE_COMMAND))\n"
        "msg = JointTorqueCommand(); msg.effort = [0.0] * 6 + [0.3]\n"
        "while True:\n"
        "    pub.publish(msg); time.sleep(0.002)\n")
    with robot.sim():
        robot.wait_for_sim()
        with robot.bridge(watchdog_period=0.25) as bridge:  # a stall of the Python source on a loaded host must not trip it before the kill
            obs = Observer(rclpy_context)
            obs.discover(robot)
            assert obs.spin_until(lambda: obs.franka is not None, 30), robot.logs()
            with process(source, tmp_path / "controller.log", env=_env()) as controller:
                assert obs.spin_until(lambda: obs.value("state") == "torque", 30), robot.logs()
                assert obs.spin_until(lambda: int(obs.value("commands_applied")) > 200, 10)
                controller.send_signal(signal.SIGKILL)
                controller.wait()
            assert obs.spin_until(lambda: obs.named("watchdog_brake"), 10), robot.logs()
            assert obs.spin_until(lambda: obs.value("state") == "held" and obs.value("robot_mode") == "Idle", 5)
            assert obs.value("watchdog_trips") == "1" and obs.status.braking and obs.status.watchdog_trips == 1
            # Valid commands again: refused, the loop does not restart by itself.
            obs.command = lambda state: np.zeros(7)
            obs.spin_for(1.0)
            assert obs.value("state") == "held" and len(obs.named("torque_start")) == 1
            assert int(obs.value("commands_refused")) > 10
            # /sim/reset moves to the start posture and re-arms; the next command starts the loop again.
            obs.command = None
            reply = obs.reset()
            assert reply.success, (reply.message, robot.logs())
            assert obs.spin_until(lambda: obs.named("reset") and obs.value("state") == "armed", 5)
            assert np.allclose(obs.states[-1][2], fr3_limits.Q_NEUTRAL, atol=0.05), obs.states[-1][2]
            obs.command = lambda state: np.zeros(7)
            assert obs.spin_until(lambda: len(obs.named("torque_start")) == 2 and obs.value("state") == "torque", 10)
            assert bridge.poll() is None
            obs.close()
    assert "libfranka's torque loop stopped" in robot.bridge_log.read_text()


@pytest.mark.component
def test_a_libfranka_error_is_reported_and_motion_waits_for_recover(tmp_path, rclpy_context):
    robot = Robot(tmp_path)
    with robot.sim() as sim:
        robot.wait_for_sim()
        with robot.bridge(watchdog_period=0.05) as bridge:
            obs = Observer(rclpy_context)
            obs.discover(robot)
            assert obs.spin_until(lambda: obs.franka is not None and obs.states, 30), robot.logs()
            obs.command = lambda state: np.zeros(7)
            assert obs.spin_until(lambda: obs.value("state") == "torque", 20), robot.logs()
            # The robot stops answering: libfranka's control loop fails (a network error, not the watchdog).
            sim.send_signal(signal.SIGSTOP)
            try:
                assert obs.spin_until(lambda: obs.named("robot_error"), 20), robot.logs()
            finally:
                sim.send_signal(signal.SIGCONT)
            assert obs.spin_until(lambda: obs.value("state") == "fault" and obs.franka["level"] == 2, 5), \
                (obs.franka, [(e.event, e.detail) for e in obs.events], robot.logs())
            assert obs.value("last_error") and obs.value("robot_errors") == "1" and obs.value("watchdog_trips") == "0"
            error = obs.named("robot_error")[0].detail
            # Commands keep coming: refused, and a reset is refused too, until recover_from_errors.
            obs.spin_for(1.5)
            assert obs.value("state") == "fault" and len(obs.named("torque_start")) == 1
            reply = obs.reset()
            assert not reply.success and "recover_from_errors" in reply.message
            reply = obs.recover()
            assert reply.success, (reply.message, robot.logs())
            assert obs.spin_until(lambda: obs.named("recovered"), 5)
            assert obs.spin_until(lambda: len(obs.named("torque_start")) == 2 and obs.value("state") == "torque", 20), \
                robot.logs()
            n = len(obs.states)
            assert obs.spin_until(lambda: len(obs.states) > n + 100, 10)
            assert bridge.poll() is None
            obs.close()
    assert f"libfranka error: {error}" in robot.bridge_log.read_text()
