"""The `policy` node over real DDS: 60 Hz actions from recorded inputs, stale-input silence,
bad-input rejection, refusal of a mismatched policy.

The test drives the node on simulation time: it publishes /clock in 1 ms
steps together with joint states recorded from the simulator (PandaSim under
the JV controller), so rates and timeouts are asserted in sim time, never in
wall-clock time.
"""
from __future__ import annotations

import subprocess
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

from ros_processes import executable, process, wait_for_discovery, wait_until
from panda_common import panda_limits, topics

pytestmark = pytest.mark.component

GOAL = np.array([0.45, 0.1, 0.35])


@pytest.fixture(scope="module")
def tiny_policy(tmp_path_factory) -> Path:
    """A real (barely trained) JV reach policy shipped into a temporary policy tree."""
    from policy_node.policy_store import ship
    from policy_node.training import TrainConfig, train

    root = tmp_path_factory.mktemp("policy")
    run = root / "run"
    train(TrainConfig(task="reach", action_space="JV", seed=0, total_steps=256, n_envs=1), run, command="test")
    return ship(run, {"note": "test policy"}, root=root / "policies")


@pytest.fixture(scope="module")
def recorded_joint_states() -> np.ndarray:
    """(n, 14) q, qd every 1 ms of 2 s of the simulator moving under a constant JV action."""
    from controller_node.spaces import make_controller
    from sim_bridge.simulation import PandaSim

    sim = PandaSim("reach", seed=0)
    ctrl = make_controller("JV", policy_dt=1 / 60)
    ctrl.reset(sim.q, sim.qd)
    action = np.array([0.1, -0.05, 0.0, 0.08, 0.0, 0.0, 0.0])
    rows = []
    for n in range(2000):
        if n % 17 == 0:
            ctrl.set_action(action, sim.q, sim.qd)
        sim.step(ctrl.torque(sim.q, sim.qd, 1e-3))
        rows.append(np.concatenate([sim.q, sim.qd]))
    return np.array(rows)


class Driver:
    """Publishes /clock, /joint_states, /goal; records /policy/action."""

    def __init__(self) -> None:
        from geometry_msgs.msg import PointStamped
        from rosgraph_msgs.msg import Clock
        from sensor_msgs.msg import JointState

        from msg_defs.msg import PolicyAction

        self.Clock, self.JointState, self.PointStamped = Clock, JointState, PointStamped
        self.node = Node("policy_test_driver")
        self.actions: list = []
        self.lock = threading.Lock()
        self.action_sub = self.node.create_subscription(PolicyAction, topics.POLICY_ACTION.name, self._on_action,
                                                        topics.qos_for(topics.POLICY_ACTION))
        self.clock_pub = self.node.create_publisher(Clock, topics.CLOCK_TOPIC.name, topics.qos_for(topics.CLOCK_TOPIC))
        self.js_pub = self.node.create_publisher(JointState, topics.JOINT_STATES.name,
                                                 topics.qos_for(topics.JOINT_STATES))
        self.goal_pub = self.node.create_publisher(PointStamped, topics.GOAL.name, topics.qos_for(topics.GOAL))
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()
        self.t_ns = 1_000_000_000  # sim time starts at 1 s
        self.sent: dict[int, np.ndarray] = {}  # stamp (ns) -> the joint state published with it
        self.latest_ns = 0  # the stamp of the newest action

    def _on_action(self, msg) -> None:
        with self.lock:
            self.actions.append(msg)
            self.latest_ns = max(self.latest_ns, msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec)

    def received(self) -> list:
        with self.lock:
            return list(self.actions)

    def _stamp(self):
        from builtin_interfaces.msg import Time
        return Time(sec=self.t_ns // 1_000_000_000, nanosec=self.t_ns % 1_000_000_000)

    def tick(self, joint_state: np.ndarray | None, names=panda_limits.JOINT_NAMES) -> None:
        """Advance sim time by 1 ms; publish the clock and (optionally) a joint state."""
        self.t_ns += 1_000_000
        clock = self.Clock()
        clock.clock = self._stamp()
        self.clock_pub.publish(clock)
        if joint_state is not None:
            js = self.JointState()
            js.header.stamp = clock.clock
            js.name = list(names)
            js.position = [float(x) for x in joint_state[:len(names)]]
            js.velocity = [float(x) for x in joint_state[7:7 + len(names)]]
            self.sent[self.t_ns] = np.asarray(joint_state, dtype=float)
            self.js_pub.publish(js)

    def goal(self, xyz=GOAL, frame: str = "world") -> None:
        msg = self.PointStamped()
        msg.header.stamp = self._stamp()
        msg.header.frame_id = frame
        msg.point.x, msg.point.y, msg.point.z = (float(v) for v in xyz)
        self.goal_pub.publish(msg)

    def run(self, seconds: float, states: np.ndarray | None, wall_period: float = 0.0005, goal_every: int = 100,
            barrier: bool = False, **kw) -> None:
        """``seconds`` of sim time in 1 ms ticks, ``wall_period`` of sleep per tick; joint state i
        of ``states`` at tick i (the last one held). ``barrier``: as the controller's lockstep policy
        barrier, at each policy step's first tick wait (2 s at most) for an action of that step, so
        that a node starved of CPU on a loaded host does not see sim time run past its steps."""
        from panda_common.sim_clock import boundary, period_of, physics_step
        for i in range(int(round(seconds * 1000))):
            self.tick(None if states is None else states[min(i, len(states) - 1)], **kw)
            n = physics_step(self.now)
            if barrier and states is not None and n == boundary(period_of(n, 60.0), 60.0):
                wait_until(lambda: self.latest_ns >= self.t_ns, 2.0, period=0.0005)
            if goal_every and i % goal_every == 0:
                self.goal()
            time.sleep(wall_period)

    @property
    def now(self) -> float:
        return self.t_ns * 1e-9

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()


@pytest.fixture
def driver():
    # Initialise and shut down here, so later test files can rclpy.init() again.
    owns_context = not rclpy.ok()
    if owns_context:
        rclpy.init()
    d = Driver()
    yield d
    d.close()
    if owns_context:
        rclpy.shutdown()


def stamp_s(msg) -> float:
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def policy_args(model: Path, **params) -> list[str]:
    args = [executable("policy"), "--ros-args", "-p", f"policy_path:={model}", "-p", "use_sim_time:=true"]
    for k, v in params.items():
        args += ["-p", f"{k}:={v}"]
    return args


def wait_for_subscribers(driver: Driver, log: Path, timeout: float = 90.0) -> None:
    """Until the node (torch and SB3 take a while to load on a busy machine) is matched with every
    endpoint of the driver, /clock included: a tick sent before then is sim time the node never saw."""
    wait_for_discovery([driver.js_pub, driver.goal_pub, driver.clock_pub, driver.action_sub], timeout, log)


def test_publishes_60_hz_from_recorded_inputs_and_goes_quiet_on_stale_input(
        tiny_policy, recorded_joint_states, driver, tmp_path):
    from stable_baselines3 import PPO

    from panda_common.tasks.observation import ObservationBuilder, ObservationSpec

    log = tmp_path / "policy.log"
    with process(policy_args(tiny_policy), log) as proc:
        wait_for_subscribers(driver, log)
        driver.run(0.3, recorded_joint_states[:1])  # settle discovery and the goal
        t0 = driver.now
        # Sim time at half speed, held at each policy step until its action, as the graph's barrier does.
        driver.run(2.0, recorded_joint_states, wall_period=0.002, barrier=True)
        hold = recorded_joint_states[-1]
        driver.run(0.5, hold[None], barrier=True)  # a still arm at the end: a known last observation
        t1 = driver.now
        time.sleep(0.3)
        window = [m for m in driver.received() if t0 + 0.1 <= stamp_s(m) <= t1]
        assert len(window) > 100, log.read_text()
        seqs = [m.seq for m in window]
        span = stamp_s(window[-1]) - stamp_s(window[0])
        # Every seq in between was published; their sim-time spacing is 1/60 s.
        rate = (seqs[-1] - seqs[0]) / span
        assert rate == pytest.approx(60.0, rel=0.05)
        assert all(m.action_space == "JV" and len(m.data) == 7 for m in window)
        assert all(-1.0 <= x <= 1.0 for m in window for x in m.data)
        # The action is the network's on the observation built by the training code.
        model = PPO.load(tiny_policy, device="cpu")
        obs = ObservationBuilder(ObservationSpec("reach")).build(hold[:7], hold[7:], GOAL)
        expected = model.predict(obs, deterministic=True)[0]
        np.testing.assert_allclose(window[-1].data, expected, atol=1e-5)
        # Each step is decided on the joint state that carries the action's stamp, though /clock runs
        # ahead of the joint states here, and nearly always on the one at the step's start on the
        # training grid (step k at floor(k 1000 / 60) ms; the driver's ticks between step starts do
        # not wait, so a state can be replaced by the next before the node takes it).
        from panda_common.sim_clock import boundary, period_of, physics_step
        builder = ObservationBuilder(ObservationSpec("reach"))
        on_grid = 0
        for m in window:
            ns = m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
            n = physics_step(ns * 1e-9)
            on_grid += n == boundary(period_of(n, 60.0), 60.0)
            state = driver.sent[ns]
            on_state = model.predict(builder.build(state[:7], state[7:], GOAL), deterministic=True)[0]
            np.testing.assert_allclose(m.data, on_state, atol=1e-5)
        assert on_grid >= 0.9 * len(window), f"{on_grid} of {len(window)} actions at their step's start"

        # Joint states stop, the clock goes on: silence after the 0.1 s timeout.
        t_stop = driver.now
        driver.run(1.0, None)
        time.sleep(0.3)
        late = [m for m in driver.received() if stamp_s(m) > t_stop + 0.1 + 1 / 60 + 0.002]
        assert late == [], [stamp_s(m) - t_stop for m in late]
        assert wait_until(lambda: "joint_states stale" in log.read_text(), 5.0), log.read_text()

        # Inputs back: actions again; the node never stopped.
        n_before = len(driver.received())
        driver.run(0.5, hold[None])
        assert wait_until(lambda: len(driver.received()) > n_before + 10, 5.0)
        assert proc.poll() is None


def test_bad_inputs_are_dropped_and_the_node_keeps_running(tiny_policy, recorded_joint_states, driver, tmp_path):
    log = tmp_path / "policy.log"
    with process(policy_args(tiny_policy), log) as proc:
        wait_for_subscribers(driver, log)
        driver.run(0.3, recorded_joint_states[:1])
        n0 = len(driver.received())
        assert n0 > 0
        # Joint states missing a joint, and a goal in another frame: rejected with the reason.
        driver.run(0.3, recorded_joint_states[:1], names=panda_limits.JOINT_NAMES[:6], goal_every=0)
        driver.goal(frame="camera")
        assert wait_until(lambda: "dropped joint state" in log.read_text()
                          and "dropped goal" in log.read_text(), 5.0), log.read_text()
        assert "joint_states stale" in log.read_text()  # bad messages do not count as fresh
        driver.run(0.3, recorded_joint_states[:1])
        assert wait_until(lambda: len(driver.received()) > n0 + 10, 5.0)
        assert proc.poll() is None


@pytest.mark.parametrize("params,message", [
    ({"action_space": "CV"}, "action space"),
    ({"task": "push"}, "task"),
    ({"task": "push", "observation_spec": "push_pose"}, "tracker does not"),
    ({"rate_hz": -1.0}, "rate_hz"),
])
def test_refuses_a_mismatched_policy_or_bad_parameters(tiny_policy, params, message):
    result = subprocess.run([str(a) for a in policy_args(tiny_policy, **params)], capture_output=True,
                            text=True, timeout=60)
    # A configuration error (exit 2, one line), not a crash that also happens to mention the word.
    assert result.returncode == 2, result.stderr
    assert "Traceback" not in result.stderr and message in result.stderr


def test_refuses_a_missing_policy(tmp_path):
    result = subprocess.run([str(a) for a in policy_args(tmp_path / "none.zip")], capture_output=True,
                            text=True, timeout=60)
    assert result.returncode == 2, result.stderr
    assert "Traceback" not in result.stderr and "does not exist" in result.stderr


def test_action_delay_publishes_each_decision_the_given_steps_later(
        tiny_policy, recorded_joint_states, driver, tmp_path):
    """With action_delay 2 the action stamped at step k is the network's on the state of step k - 2 (the
    policy_eval --action-delay rule, policy_node.action_delay), the first decision standing in before."""
    from stable_baselines3 import PPO

    from panda_common.tasks.observation import ObservationBuilder, ObservationSpec

    log = tmp_path / "policy.log"
    with process(policy_args(tiny_policy, action_delay=2), log) as proc:
        wait_for_subscribers(driver, log)
        driver.run(0.3, recorded_joint_states[:1])
        driver.run(1.0, recorded_joint_states, wall_period=0.002, barrier=True)
        time.sleep(0.3)
        assert proc.poll() is None
    model = PPO.load(tiny_policy, device="cpu")
    builder = ObservationBuilder(ObservationSpec("reach"))

    def decision(msg) -> np.ndarray:
        state = driver.sent[msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec]
        return model.predict(builder.build(state[:7], state[7:], GOAL), deterministic=True)[0]

    by_seq = {m.seq: m for m in driver.received()}
    pairs = [(by_seq[s], by_seq[s - 2]) for s in sorted(by_seq) if s - 2 in by_seq]
    assert len(pairs) > 30, log.read_text()
    moved = 0
    for late, early in pairs:
        np.testing.assert_allclose(late.data, decision(early), atol=1e-5)
        moved += not np.allclose(decision(late), decision(early), atol=1e-4)
    assert moved > 10  # the arm moves: a decision two steps old is another action than the step's own
    first = min(by_seq)
    if first == 0 and 1 in by_seq:  # the first decision stands in for the first two steps
        np.testing.assert_allclose(by_seq[1].data, by_seq[0].data, atol=1e-6)
