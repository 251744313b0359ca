"""The `controller` node over real DDS against a separate PandaSim joint-state process.

Covers: driving the arm, rejection of bad actions (wrong space, NaN, wrong
dimension) with the last good target held, the 100 ms action watchdog
(hold), the 20 ms joint-state watchdog (no torque), parameter validation,
lockstep mode, and the RMP space with its goal from /goal (bad goals
rejected); the node is still running after each.
"""
from __future__ import annotations

import math
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

from ros_processes import ROOT, executable, process, wait_for_discovery, wait_until
from controller_node.config import ControllerConfig
from panda_common import panda_limits, topics

pytestmark = pytest.mark.component

PARAMS = ROOT / "controller_node" / "config" / "controller.yaml"
JV_SPEED = 0.2 * ControllerConfig().joint_velocity_limit[0]  # the node's default velocity_scale


class Probe:
    """The test's own node: records what the controller publishes, sends actions and pauses."""

    def __init__(self) -> None:
        from msg_defs.msg import ControllerState, JointTorqueCommand, PolicyAction
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Bool

        self.PolicyAction, self.Bool = PolicyAction, Bool
        self.node = Node("controller_test_probe")
        self.states: list[tuple[float, object]] = []
        self.torques: list[float] = []
        self.commands: list = []  # the torque command messages
        self.joint_states: list[tuple[float, np.ndarray]] = []
        self.positions: list[np.ndarray] = []
        n = self.node
        # Every subscription is made here, before the executor thread spins.
        self.subscriptions = [
            n.create_subscription(ControllerState, topics.CONTROLLER_STATE.name,
                                  lambda m: self.states.append((time.monotonic(), m)),
                                  topics.qos_for(topics.CONTROLLER_STATE)),
            n.create_subscription(JointTorqueCommand, topics.TORQUE_COMMAND.name,
                                  lambda m: (self.torques.append(time.monotonic()), self.commands.append(m)),
                                  topics.qos_for(topics.TORQUE_COMMAND)),
            n.create_subscription(JointState, topics.JOINT_STATES.name,
                                  lambda m: (self.joint_states.append((time.monotonic(), np.array(m.velocity))),
                                             self.positions.append(np.array(m.position))),
                                  topics.qos_for(topics.JOINT_STATES))]
        self.action_pub = n.create_publisher(PolicyAction, topics.POLICY_ACTION.name,
                                             topics.qos_for(topics.POLICY_ACTION))
        self.pause_pub = n.create_publisher(Bool, "/joint_state_source/pause", 10)
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(n)
        self._thread = threading.Thread(target=self.executor.spin, daemon=True)
        self._thread.start()
        self.seq = 0
        self.sent: list[tuple[float, str, list[float]]] = []  # (send time, space, values)

    def discover(self, log: Path, *more) -> None:
        """Until the source and the controller are matched with every endpoint of the probe."""
        wait_for_discovery([*self.subscriptions, self.action_pub, self.pause_pub, *more], 60.0, log)

    def send(self, space: str, data) -> None:
        msg = self.PolicyAction()
        msg.action_space = space
        msg.data = [float(x) for x in data]
        self.seq += 1
        msg.seq = self.seq
        self.action_pub.publish(msg)
        self.sent.append((time.monotonic(), space, list(msg.data)))

    def stream(self, space: str, data, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.send(space, data)
            time.sleep(1 / 60)

    def pause(self, flag: bool) -> None:
        msg = self.Bool()
        msg.data = flag
        self.pause_pub.publish(msg)

    def last_state(self):
        return self.states[-1][1] if self.states else None

    def states_since(self, t: float) -> list:
        return [m for (ts, m) in list(self.states) if ts >= t]

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()


@pytest.fixture
def probe():
    rclpy.init()
    p = Probe()
    try:
        yield p
    finally:
        p.close()
        rclpy.shutdown()


def source_args(mode: str) -> list[str]:
    return [sys.executable, "-m", "controller_node.joint_state_source", "--mode", mode, "--profile", "rotor"]


def controller_args(*params: str) -> list[str]:
    args = [executable("controller"), "--ros-args", "--params-file", PARAMS]
    for p in params:
        args += ["-p", p]
    return args


def neutral_state(ms: int):
    """A JointState of the arm at rest in its neutral posture, stamped ``ms`` of sim time."""
    from sensor_msgs.msg import JointState

    msg = JointState()
    msg.header.stamp.sec, msg.header.stamp.nanosec = 0, ms * 1_000_000
    msg.name = list(panda_limits.JOINT_NAMES)
    msg.position = [float(v) for v in panda_limits.Q_NEUTRAL]
    msg.velocity = [0.0] * 7
    return msg


def jv_action() -> list[float]:
    return [0.2, 0, 0, 0, 0, 0, 0]


def test_realtime_node_drives_rejects_bad_actions_and_keeps_its_watchdogs(probe, tmp_path):
    log = tmp_path / "controller.log"
    with process(source_args("realtime"), tmp_path / "source.log") as source, \
            process(controller_args("action_space:=JV", "mode:=realtime"), log) as ctrl:
        probe.discover(log)
        assert wait_until(lambda: probe.last_state() is not None and probe.torques, 60), log.read_text()
        # Before the first action: holding the start position.
        assert wait_until(lambda: probe.last_state().holding and not probe.last_state().joint_state_stale, 10)

        probe.stream("JV", jv_action(), 1.0)
        state = probe.last_state()
        assert not state.holding and state.qd_desired[0] == pytest.approx(JV_SPEED)
        # Realtime on a loaded machine: the source's and the controller's 1 kHz ticks
        # need not keep pace (q_d advances per controller tick), so only "driven forward".
        assert probe.joint_states[-1][1][0] > 0.4 * JV_SPEED
        assert state.action_space == "JV" and not state.safety_layer_enabled
        assert state.loop_period > 0 and state.compute_time > 0

        # Bad actions (between good ones, 1/60 s apart: the action QoS keeps only the
        # latest message): each is counted, the last good target stays.
        rejected = state.rejected_actions
        t_bad = time.monotonic()
        for bad in (("CV", [0.1, 0.0, 0.0]), ("JV", [0.0, float("nan"), 0, 0, 0, 0, 0]),
                    ("JV", [0.1, 0.2, 0.3])):
            probe.send(*bad)
            time.sleep(1 / 60)
            probe.send("JV", jv_action())
            time.sleep(1 / 60)
        # Good actions go on while the count is awaited: a pause longer than the 100 ms action
        # timeout would be a hold, which the assertion below must not see.
        assert wait_until(lambda: (probe.send("JV", jv_action()),
                                   probe.last_state().rejected_actions == rejected + 3)[1], 5, period=1 / 60)
        recent = probe.states_since(t_bad)
        assert recent and all(m.qd_desired[0] == pytest.approx(JV_SPEED) for m in recent if not m.holding)
        # A hold is the watchdog's right answer only where this process itself let more than the 100 ms
        # action timeout pass between good actions (a starved test process on a loaded machine).
        good = [t for (t, space, values) in probe.sent if space == "JV" and values == jv_action()]
        last_before = max(t for t in good if t < t_bad)
        gaps = np.diff([last_before, *[t for t in good if t >= t_bad]])
        if gaps.max() < 0.08:
            assert not any(m.holding for m in recent)

        # No good action for > 100 ms: hold (zero-velocity target), the arm stops.
        assert wait_until(lambda: probe.last_state().holding, 2)
        assert all(v == 0.0 for v in probe.last_state().qd_desired)
        assert wait_until(lambda: abs(probe.joint_states[-1][1][0]) < 0.02, 5)

        # No joint state for > 20 ms: no torque at all, reported in the state.
        probe.pause(True)
        assert wait_until(lambda: probe.last_state().joint_state_stale, 5)
        t_stale = time.monotonic()
        time.sleep(0.3)
        assert not [t for t in probe.torques if t > t_stale + 0.05]
        assert all(m.joint_state_stale for m in probe.states_since(t_stale + 0.05))
        probe.pause(False)
        assert wait_until(lambda: not probe.last_state().joint_state_stale, 5)
        t_back = time.monotonic()
        assert wait_until(lambda: [t for t in probe.torques if t > t_back], 5)
        assert probe.last_state().holding

        # Still driving after all that.
        probe.stream("JV", jv_action(), 0.7)
        assert probe.joint_states[-1][1][0] > 0.4 * JV_SPEED
        assert ctrl.poll() is None and source.poll() is None
    text = log.read_text()
    assert "action rejected: space 'CV' but this controller runs 'JV'" in text
    assert "action rejected: not finite" in text
    assert "action rejected: JV needs 7 values, got 3" in text
    assert "no joint state for 20 ms" in text


def test_lockstep_node_ticks_on_each_joint_state(probe, tmp_path):
    log = tmp_path / "controller.log"
    with process(source_args("lockstep"), tmp_path / "source.log") as source, \
            process(controller_args("action_space:=JV", "mode:=lockstep", "safety_layer:=true"), log) as ctrl:
        probe.discover(log)
        # States come every 100 ticks and at policy steps, torques every tick.
        assert wait_until(lambda: len(probe.torques) > 50 and probe.last_state() is not None, 60), log.read_text()
        assert probe.last_state().safety_layer_enabled
        # Lockstep runs as fast as the round trip allows: stream until 1 s of simulated time.
        ticks0, end = len(probe.torques), time.monotonic() + 60
        while len(probe.torques) - ticks0 < 1000 and time.monotonic() < end:
            probe.stream("JV", jv_action(), 0.1)
        state = probe.last_state()
        assert not state.holding and state.qd_desired[0] == pytest.approx(JV_SPEED, rel=0.02)
        # Lockstep: one physics step per tick, so the arm tracks the target exactly.
        assert probe.joint_states[-1][1][0] == pytest.approx(JV_SPEED, rel=0.05)
        probe.pause(True)
        assert wait_until(lambda: probe.last_state().joint_state_stale, 5)
        assert ctrl.poll() is None and source.poll() is None


def test_lockstep_answers_a_republished_joint_state_with_the_same_command_without_ticking(probe, tmp_path):
    """The sim bridge republishes the state it waits on when no command came within its resend
    timeout: ticking again would integrate the targets one period too far."""
    from sensor_msgs.msg import JointState

    commands = probe.commands
    state_pub = probe.node.create_publisher(JointState, topics.JOINT_STATES.name, topics.qos_for(topics.JOINT_STATES))
    log = tmp_path / "controller.log"

    def publish(ms: int) -> None:
        state_pub.publish(neutral_state(ms))

    # Every tick's state published (the default is one per policy step and every 100 ticks): the
    # count of states is the count of ticks.
    with process(controller_args("action_space:=JV", "mode:=lockstep", "joint_state_timeout:=5.0",
                                 "state_publish_divider:=1"), log) as ctrl:
        assert wait_until(lambda: (publish(1), len(commands) > 0)[1], 30, period=0.2), log.read_text()
        time.sleep(0.3)
        probe.send("JV", jv_action())
        time.sleep(0.3)
        n0, states0 = len(commands), len(probe.states)
        publish(2)
        assert wait_until(lambda: len(commands) > n0, 5)
        for _ in range(3):  # the same state again: the same command, no new tick
            time.sleep(0.1)
            publish(2)
        assert wait_until(lambda: len(commands) >= n0 + 3, 5), len(commands) - n0
        time.sleep(0.2)
        ticked = commands[n0]
        assert all(c.seq == ticked.seq and list(c.effort) == list(ticked.effort) for c in commands[n0:])
        assert len(probe.states) == states0 + 1  # one tick, one /controller/state
        publish(3)
        assert wait_until(lambda: commands[-1].seq == ticked.seq + 1, 5)
        assert ctrl.poll() is None


def test_a_copy_of_an_action_already_taken_is_ignored_and_anything_else_is_taken(probe, tmp_path):
    """A policy resends its action while the sim waits at the step it was for (clas.agent_node: its first copy
    may precede the controller's match); a copy (the same stamp, seq and data) must not be applied a second time,
    while another action, and every bad one however often it comes, is taken and counted as before."""
    state_pub = probe.node.create_publisher(neutral_state(0).__class__, topics.JOINT_STATES.name,
                                            topics.qos_for(topics.JOINT_STATES))
    log = tmp_path / "controller.log"

    def publish(ms: int) -> None:
        state_pub.publish(neutral_state(ms))

    def act(seq: int, data) -> None:
        msg = probe.PolicyAction()
        msg.action_space, msg.seq = "JV", seq
        msg.data = [float(v) for v in data]
        probe.action_pub.publish(msg)
        time.sleep(0.3)

    def after(ms: int):
        n = len(probe.states)
        publish(ms)
        assert wait_until(lambda: len(probe.states) > n, 5), log.read_text()
        return probe.last_state()

    forward, backward = [0.5] + [0.0] * 6, [-0.5] + [0.0] * 6
    with process(controller_args("action_space:=JV", "mode:=lockstep", "joint_state_timeout:=5.0",
                                 "state_publish_divider:=1", "safety_layer:=false", "action_timeout:=5.0"),
                 log) as ctrl:
        assert wait_until(lambda: (publish(1), len(probe.commands) > 0)[1], 30, period=0.2), log.read_text()
        time.sleep(0.3)
        act(7, forward)
        target = after(2).qd_desired[0]
        assert target > 0.0
        act(7, forward)  # a copy
        assert after(3).qd_desired[0] == pytest.approx(target)
        act(7, backward)  # the same seq and stamp, other values: not a copy
        assert after(4).qd_desired[0] == pytest.approx(-target)
        rejected = probe.last_state().rejected_actions
        act(9, [math.nan] * 7)
        act(9, [math.nan] * 7)  # the same bad message again: rejected again
        state = after(5)
        assert state.rejected_actions == rejected + 2 and state.qd_desired[0] == pytest.approx(-target)
        assert ctrl.poll() is None
    assert "1 repeated actions ignored" in log.read_text(), log.read_text()


@pytest.mark.parametrize("param, message", [
    ("action_space:=JA", "action_space must be one of"),
    ("stiffness:=[1.0, 2.0]", "stiffness needs 7 values"),
    ("mode:=fast", "mode must be one of"),
])
def test_invalid_parameters_stop_the_node_with_a_clear_error(param, message):
    result = subprocess.run([str(a) for a in controller_args(param)], capture_output=True, text=True, timeout=60)
    assert result.returncode == 2, result.stderr
    assert "Traceback" not in result.stderr and message in result.stderr


def test_rmp_node_takes_its_goal_from_the_goal_topic_and_drives_the_tcp_there(probe, tmp_path):
    from geometry_msgs.msg import PointStamped

    from panda_common.panda_model import PandaKinematics

    positions = probe.positions
    goal_pub = probe.node.create_publisher(PointStamped, topics.GOAL.name, topics.qos_for(topics.GOAL))
    goal = np.array([0.45, 0.15, 0.35])
    log = tmp_path / "controller.log"
    with process(source_args("lockstep"), tmp_path / "source.log") as source, \
            process(controller_args("action_space:=RMP", "mode:=lockstep"), log) as ctrl:
        probe.discover(log, goal_pub)
        assert wait_until(lambda: len(probe.torques) > 50, 60), log.read_text()
        for bad in ([0.4, float("nan"), 0.3], None):
            msg = PointStamped()
            msg.header.frame_id = "world" if bad is not None else "camera"
            msg.point.x, msg.point.y, msg.point.z = bad or [0.4, 0.0, 0.3]
            goal_pub.publish(msg)
        msg = PointStamped()
        msg.header.frame_id = topics.WORLD_FRAME
        msg.point.x, msg.point.y, msg.point.z = goal.tolist()
        assert wait_until(lambda: (goal_pub.publish(msg), "RMP goal 0.450" in log.read_text())[1], 10), \
            log.read_text()
        ticks0, end = len(probe.torques), time.monotonic() + 90
        while len(probe.torques) - ticks0 < 2000 and time.monotonic() < end:  # 2 s of sim time
            probe.stream("RMP", np.zeros(7), 0.1)  # a = 0: the baseline attractor alone
        tcp = PandaKinematics().forward(positions[-1])[0]
        assert np.linalg.norm(tcp - goal) < 0.03, f"TCP {tcp} goal {goal}"
        text = log.read_text()
        assert "goal rejected: need 3 finite" in text and "goal rejected: frame 'camera'" in text
        assert ctrl.poll() is None and source.poll() is None
