"""The `clas_agent` node over real DDS: it acts on its own arm's joint states and the pot pose, as its core does,
drops bad messages with the reason and keeps running, and refuses a bad configuration."""
from __future__ import annotations

import subprocess

import numpy as np
import pytest
import rclpy
from geometry_msgs.msg import PoseStamped
from msg_defs.msg import PolicyAction
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from sensor_msgs.msg import JointState

from clas.agent import ClasAgent
from clas.decentralised import DEFAULT_POLICY_DIR
from panda_common import panda_limits, raw_cdr, topics
from ros_processes import executable, process, wait_for_discovery, wait_until
from sim_bridge.lift_sim import LiftSim

pytestmark = pytest.mark.component

AGENT = 1


class Probe:
    """The test's side of agent AGENT's topics: its joint states and /pot/pose out, its actions in."""

    def __init__(self) -> None:
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = Node("agent_probe", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        ns = topics.arm_namespace(AGENT)
        self.joint_pub = self.node.create_publisher(JointState, topics.in_namespace(topics.JOINT_STATES, ns).name,
                                                    topics.qos_for(topics.JOINT_STATES))
        self.pose_pub = self.node.create_publisher(PoseStamped, topics.POT_POSE.name, topics.qos_for(topics.POT_POSE))
        self.actions: list[PolicyAction] = []
        self.sub = self.node.create_subscription(PolicyAction, topics.in_namespace(topics.POLICY_ACTION, ns).name,
                                                 self.actions.append, topics.qos_for(topics.POLICY_ACTION))

    def spin(self) -> None:
        self.executor.spin_once(timeout_sec=0.02)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self.context.try_shutdown()


@pytest.fixture
def probe():
    p = Probe()
    yield p
    p.close()


def _pose(stamp_ns: int, position, quat, frame: str = topics.WORLD_FRAME) -> PoseStamped:
    msg = PoseStamped()
    msg.header.frame_id = frame
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
    p, o = msg.pose.position, msg.pose.orientation
    p.x, p.y, p.z = (float(v) for v in position)
    o.w, o.x, o.y, o.z = (float(v) for v in quat)
    return msg


def test_agent_node_acts_as_its_core_on_its_own_inputs_and_survives_bad_ones(probe, tmp_path):
    sim = LiftSim(seed=2)
    q, qd = sim.q(AGENT), sim.qd(AGENT)
    position, quat = sim.pot_pose()
    expected = ClasAgent(DEFAULT_POLICY_DIR, AGENT).act_on_state(q, qd, position, quat)
    encoder = raw_cdr.JointStateEncoder(panda_limits.JOINT_NAMES)
    joint_pub, pose_pub, actions, sub, spin = probe.joint_pub, probe.pose_pub, probe.actions, probe.sub, probe.spin
    other_pub = probe.node.create_publisher(JointState, topics.in_namespace(topics.JOINT_STATES, "arm_0").name,
                                            topics.qos_for(topics.JOINT_STATES))
    log = tmp_path / "agent.log"
    with process([executable("clas_agent"), "--ros-args", "-p", f"agent:={AGENT}"], log) as proc:
        wait_for_discovery([joint_pub, pose_pub, sub], log=log)
        # Bad input first: a pose off the unit quaternion, one in another frame, a state missing a joint,
        # and another arm's state: nothing may come of them.
        # (Sent until they are seen: a best-effort message sent while the node's side of the discovery is
        # still under way is lost.)
        reasons = ("unit quaternion", "frame 'arm_0_link0'", "joints ['panda_joint7'] missing")

        def send_bad() -> bool:
            pose_pub.publish(_pose(0, position, [1.0, 0.0, 0.0, 0.5]))
            pose_pub.publish(_pose(0, position, quat, frame="arm_0_link0"))
            joint_pub.publish(raw_cdr.encode_joint_state(0, 0, panda_limits.JOINT_NAMES[:6], q[:6], qd[:6],
                                                         qd[:6]))
            other_pub.publish(encoder.encode(0, 0, q, qd, np.zeros(7)))
            spin()
            return all(r in log.read_text() for r in reasons)

        assert wait_until(send_bad, 30, period=0.2), log.read_text()
        assert not actions and proc.poll() is None
        # Good input: the pose, then the state that starts policy step 0: one action, the core's.

        def send_good() -> bool:
            pose_pub.publish(_pose(0, position, quat))
            spin()
            joint_pub.publish(encoder.encode(0, 0, q, qd, np.zeros(7)))
            spin()
            return bool(actions)

        assert wait_until(send_good, 30, period=0.2), log.read_text()
        np.testing.assert_allclose(actions[0].data, expected, atol=1e-6)
        assert actions[0].action_space == "JV" and actions[0].header.stamp.sec == 0
        # Step 0 is decided once, however often its state comes: every further copy of its state (the
        # bridge resends the state it waits at) sends the same action again, same seq, for a controller
        # that may not have been matched when the first went out.
        assert all(a.seq == actions[0].seq and list(a.data) == list(actions[0].data) for a in actions)
        n = len(actions)
        assert wait_until(lambda: (joint_pub.publish(encoder.encode(0, 0, q, qd, np.zeros(7))), spin(),
                                   len(actions) > n)[2], 10, period=0.1)
        assert all(a.seq == actions[0].seq and list(a.data) == list(actions[0].data) for a in actions)
        # A state in the middle of a policy step decides nothing.
        joint_pub.publish(encoder.encode(0, 1_000_000, q, qd, np.zeros(7)))
        n = len(actions)
        assert not wait_until(lambda: (spin(), len(actions) > n)[1], 1.0)
        assert proc.poll() is None


@pytest.mark.parametrize("args, message", [
    (["-p", "agent:=2"], r"agent must be an integer in \[0, 2\)"),
    (["-p", "policy_dir:=/nonexistent"], "not a clas.export directory"),
    (["-p", "arm_namespace:=arm-1"], "namespace"),
])
def test_a_bad_configuration_stops_the_node_with_a_clear_error(args, message):
    import re
    result = subprocess.run([str(executable("clas_agent")), "--ros-args", *args], capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == 2, result.stderr
    assert re.search(message, result.stderr), result.stderr


def test_the_state_before_a_policy_step_outlasts_the_bridges_resends_of_the_steps_own(probe, tmp_path):
    """o_i's TCP pose comes from the state 1 ms before the step's. While the sim waits at a step the bridge
    resends that step's state every 10 ms; an agent held off meanwhile (here: stopped, as a loaded host's
    scheduler can) must still find the earlier state when it wakes, not only copies of the later one."""
    import signal
    import time

    sim = LiftSim(seed=3)
    q, qd = sim.q(AGENT), sim.qd(AGENT)
    position, quat = sim.pot_pose()
    q_before, q_step = q + 0.02, q + 0.05  # the states at 49 and 50 ms differ, so the action says which was used
    core = ClasAgent(DEFAULT_POLICY_DIR, AGENT)
    expected = core.act(core.agent_observation(q_step, qd, q_before), core.central_observation(position, quat))
    encoder = raw_cdr.JointStateEncoder(panda_limits.JOINT_NAMES)
    joint_pub, pose_pub, actions, sub, spin = probe.joint_pub, probe.pose_pub, probe.actions, probe.sub, probe.spin
    log = tmp_path / "agent.log"
    step_ns = 50_000_000
    with process([executable("clas_agent"), "--ros-args", "-p", f"agent:={AGENT}"], log) as proc:
        wait_for_discovery([joint_pub, pose_pub, sub], log=log)

        def decided(stamp_ns: int, send) -> bool:
            send()
            spin()
            return any(a.header.stamp.nanosec == stamp_ns for a in actions)

        # The first decision (step 0) takes its own state by rule.
        assert wait_until(lambda: decided(0, lambda: (pose_pub.publish(_pose(0, position, quat)),
                                                      joint_pub.publish(encoder.encode(0, 0, q, qd, qd * 0)))),
                          30, period=0.2), log.read_text()
        # Step 1's pose, then, with the agent stopped, the state at 49 ms and 30 resends of the one at 50 ms.
        assert wait_until(lambda: (pose_pub.publish(_pose(step_ns, position, quat)), spin(),
                                   "pot pose" not in log.read_text())[2], 1.0)
        time.sleep(0.3)
        proc.send_signal(signal.SIGSTOP)
        try:
            joint_pub.publish(encoder.encode(0, step_ns - 1_000_000, q_before, qd, qd * 0))
            for _ in range(30):
                joint_pub.publish(encoder.encode(0, step_ns, q_step, qd, qd * 0))
            # Held off for 3 s: a reader's shared-memory port is declared dead, and what it queued dropped, when
            # its listener has not woken for the port's healthy-check timeout. Fast DDS's default, 1 s, lost this
            # whole burst in every 3 s stop, and in a suite under load in some 0.1-0.5 s ones; the nodes' profile
            # sets 10 s (panda_common/config/fastdds_node.xml).
            time.sleep(3.0)
        finally:
            proc.send_signal(signal.SIGCONT)
        assert wait_until(lambda: decided(step_ns, lambda: None), 30, period=0.1), log.read_text()
        first = next(a for a in actions if a.header.stamp.nanosec == step_ns)
        np.testing.assert_allclose(first.data, expected, atol=1e-6)
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=30)
    assert "0 steps after the first without the state 1 ms before" in log.read_text(), log.read_text()
