"""Fault tests on the running graph: dead, stalled and lying nodes; nothing unsafe commanded, nothing lost."""
from __future__ import annotations

import math
import os
import signal
import time
from pathlib import Path

import numpy as np
import pytest

from bags.reader import BagReader
from panda_common import panda_limits, topics
from test_graph_support import Observer, policy_path, running_graph, stamp
from ros_processes import wait_for_discovery, wait_until

pytestmark = pytest.mark.system


def _publisher(observer: Observer, topic: topics.Topic):
    from test_graph_support import _msg_type
    return observer.node.create_publisher(_msg_type(topic.type), topic.name, topics.qos_for(topic))


def _wait_for_quiet(observer: Observer, topic: topics.Topic, quiet_for: float, timeout: float) -> bool:
    """True once no message on ``topic`` arrived for ``quiet_for`` s; False after ``timeout`` s."""
    deadline = time.monotonic() + timeout
    count, since = len(observer.get(topic)), time.monotonic()
    while time.monotonic() < deadline:
        time.sleep(0.05)
        now_count = len(observer.get(topic))
        if now_count != count:
            count, since = now_count, time.monotonic()
        elif time.monotonic() - since >= quiet_for:
            return True
    return False


def _environ(pid: int) -> bytes:
    try:
        return Path(f"/proc/{pid}/environ").read_bytes()
    except (FileNotFoundError, ProcessLookupError):
        return b""


def _last(observer: Observer, topic: topics.Topic):
    messages = observer.get(topic)
    return messages[-1][2] if messages else None


def test_a_killed_controller_lets_the_sim_brake(tmp_path):
    # Realtime: a lockstep sim waits for the next command instead of running on without one.
    realtime = {"sim_bridge": {"mode": "realtime"}, "controller": {"mode": "realtime"}}
    observer = Observer([topics.TORQUE_COMMAND, topics.BRIDGE_STATUS])
    try:
        with running_graph(tmp_path, "reach", realtime, without=("policy",)) as launcher:
            assert observer.wait_for(topics.TORQUE_COMMAND, 200, timeout=90)
            assert observer.wait_for(topics.BRIDGE_STATUS, 1, timeout=30)
            trips0 = _last(observer, topics.BRIDGE_STATUS).watchdog_trips
            launcher.running["controller"].proc.send_signal(signal.SIGKILL)
            # The robot side's watchdog (20 ms of robot time, tested in test_sim_core) brakes and
            # stays braking: no command comes any more.
            assert wait_until(lambda: _last(observer, topics.BRIDGE_STATUS).braking
                              and _last(observer, topics.BRIDGE_STATUS).watchdog_trips > trips0, timeout=30)
            time.sleep(1.0)
            assert _last(observer, topics.BRIDGE_STATUS).braking
            launcher.poll()
            assert "sim_bridge" in launcher.running and "controller" not in launcher.running
    finally:
        observer.close()
    assert "braking by joint damping" in (tmp_path / "log" / "sim_bridge.log").read_text()


def test_a_stalled_sim_stops_the_controller_commanding(tmp_path):
    observer = Observer([topics.TORQUE_COMMAND, topics.CONTROLLER_STATE])
    try:
        with running_graph(tmp_path, "reach", {}, without=("policy",)) as launcher:
            assert observer.wait_for(topics.TORQUE_COMMAND, 200, timeout=90)
            sim = launcher.running["sim_bridge"].proc
            os.killpg(sim.pid, signal.SIGSTOP)
            stopped_ns = time.time_ns()
            try:
                # Commands already in flight still arrive: the observer takes in 1 kHz in a Python
                # thread and may lag by some hundred ms under load. So what counts is when the
                # controller *sent* a command (its DDS source stamp): none more than 0.3 s after the
                # stall, its 20 ms watchdog plus a loaded host's scheduling (a controller that kept
                # commanding would send ~1000 a second).
                quiet = _wait_for_quiet(observer, topics.TORQUE_COMMAND, quiet_for=0.3, timeout=10.0)
                states_from = len(observer.get(topics.CONTROLLER_STATE))
                time.sleep(1.5)
                commands_while_stale = observer.published_after(topics.TORQUE_COMMAND, stopped_ns + 300_000_000)
                reported_stale = any(m.joint_state_stale for _, _, m in
                                     observer.get(topics.CONTROLLER_STATE)[states_from:])
            finally:
                os.killpg(sim.pid, signal.SIGCONT)
            resumed_from = len(observer.get(topics.TORQUE_COMMAND))
            assert wait_until(lambda: len(observer.get(topics.TORQUE_COMMAND)) > resumed_from + 100, timeout=30)
            assert not _last(observer, topics.CONTROLLER_STATE).joint_state_stale
            launcher.poll()
            assert set(launcher.running) == {"sim_bridge", "controller"}
    finally:
        observer.close()
    assert quiet, "torque commands kept arriving for 10 s after the sim stopped"
    assert commands_while_stale == 0, "the controller kept commanding a robot it no longer hears"
    # Its joint-state watchdog runs on wall time, so it reports the stall though /clock stopped.
    assert reported_stale, "the controller did not report the missing joint states"


def test_malformed_messages_are_rejected_counted_and_every_node_keeps_running(tmp_path):
    from geometry_msgs.msg import PointStamped
    from msg_defs.msg import JointTorqueCommand, PolicyAction
    from sensor_msgs.msg import Image, JointState
    observer = Observer([topics.CONTROLLER_STATE, topics.BRIDGE_STATUS, topics.OBJECT_POSITION,
                         topics.TORQUE_COMMAND])
    try:
        with running_graph(tmp_path, "push", {}, without=("policy",)) as launcher:
            assert observer.wait_for(topics.OBJECT_POSITION, 5, timeout=120), "tracker silent"
            action_pub = _publisher(observer, topics.POLICY_ACTION)
            torque_pub = _publisher(observer, topics.TORQUE_COMMAND)
            joint_pub = _publisher(observer, topics.JOINT_STATES)
            image_pub = _publisher(observer, topics.CAMERA_IMAGE)
            goal_pub = _publisher(observer, topics.GOAL)
            # Every malformed message must reach its node, or there is nothing to see rejected.
            wait_for_discovery([action_pub, torque_pub, joint_pub, image_pub], timeout=60)
            # Both counters' baselines: the status streams may start after the tracker's.
            assert observer.wait_for(topics.CONTROLLER_STATE, 1, timeout=30), "no controller state"
            assert observer.wait_for(topics.BRIDGE_STATUS, 1, timeout=30), "no bridge status"
            rejected0 = _last(observer, topics.CONTROLLER_STATE).rejected_actions
            sim_rejected0 = _last(observer, topics.BRIDGE_STATUS).commands_rejected
            bad_actions = [("JV", [math.nan] * 7), ("JV", [0.0] * 3), ("CV", [0.0] * 3)]
            for space, data in bad_actions:
                action_pub.publish(PolicyAction(action_space=space, data=data))
                time.sleep(0.2)
            # The command queue keeps the last message only: the controller's own 1 kHz commands
            # overwrite some of these before the sim reads them, so send each a few times.
            for effort in ([math.nan] * 7, [0.0] * 5):
                for _ in range(20):
                    torque_pub.publish(JointTorqueCommand(effort=effort))
                    time.sleep(0.01)
            names = list(panda_limits.JOINT_NAMES)
            joint_pub.publish(JointState(name=names, position=[math.nan] * 7, velocity=[0.0] * 7))
            joint_pub.publish(JointState(name=names[:3], position=[0.0] * 3, velocity=[0.0] * 3))
            # The image queue keeps the latest frame only, and the bridge's own frames follow fast when
            # nothing holds sim time (no policy here): a single bad image can be overwritten unseen.
            for _ in range(10):
                image_pub.publish(Image(height=128, width=128, encoding="32FC7", step=128, data=bytes(128 * 128)))
                time.sleep(0.02)
            goal_pub.publish(PointStamped())  # a goal the sim did not set: harmless to sim and controller
            assert wait_until(lambda: _last(observer, topics.CONTROLLER_STATE).rejected_actions
                              >= rejected0 + len(bad_actions), timeout=20)
            assert wait_until(lambda: _last(observer, topics.BRIDGE_STATUS).commands_rejected
                              >= sim_rejected0 + 2, timeout=20)
            count = len(observer.get(topics.OBJECT_POSITION))
            assert wait_until(lambda: len(observer.get(topics.OBJECT_POSITION)) > count + 5, timeout=60), \
                "the tracker stopped after a bad image"
            # The controller's commands (seq > 0), not the malformed ones this test sent.
            efforts = np.array([m.effort for _, _, m in observer.get(topics.TORQUE_COMMAND) if m.seq > 0])
            launcher.poll()
            assert set(launcher.running) == {"sim_bridge", "controller", "thor_tracker"}, launcher.exit_codes
    finally:
        observer.close()
    assert np.all(np.isfinite(efforts)) and efforts.shape[1] == 7
    assert np.all(np.abs(efforts) <= np.asarray(panda_limits.TAU_MAX) + 1e-9)
    logs = tmp_path / "log"
    assert "image rejected" in (logs / "thor_tracker.log").read_text()
    controller_log = (logs / "controller.log").read_text()
    assert controller_log.count("joint state") >= 1 or "rejected" in controller_log


def test_a_sigkilled_recorder_leaves_a_bag_readable_to_its_last_second(tmp_path):
    bag = tmp_path / "bag"
    observer = Observer([topics.JOINT_STATES])
    try:
        with running_graph(tmp_path, "reach", {}, without=("policy",), record=bag) as launcher:
            assert observer.wait_for(topics.JOINT_STATES, 500, timeout=90)
            time.sleep(4.0)
            launcher.running["bag_recorder"].proc.send_signal(signal.SIGKILL)
            killed_at = time.time()
            launcher.poll()
    finally:
        observer.close()
    with BagReader(bag) as reader:
        states = reader.joint_states()
        commands = reader.message_count(topics.TORQUE_COMMAND.name)
    assert len(states) > 500 and commands > 500
    assert killed_at - states.bag_t[-1] <= 1.0 + 0.5, f"lost {killed_at - states.bag_t[-1]:.2f} s"
    assert np.all(np.diff(states.t) >= 0), "a repaired bag must read in order"


def test_a_killed_policy_makes_the_controller_hold_and_the_episode_resumes(tmp_path):
    overrides = {"policy": {"policy_path": str(policy_path("reach"))}}
    observer = Observer([topics.POLICY_ACTION, topics.CONTROLLER_STATE, topics.GT_EE_POSE])
    try:
        with running_graph(tmp_path, "reach", overrides, seed=2) as launcher:
            assert observer.wait_for(topics.POLICY_ACTION, 30, timeout=120)
            launcher.running["policy"].proc.send_signal(signal.SIGKILL)
            assert wait_until(lambda: _last(observer, topics.CONTROLLER_STATE).holding, timeout=30)
            # Read only now: an action published just before the kill may still have been on its way.
            last_action = stamp(_last(observer, topics.POLICY_ACTION))
            hold_at = min(stamp(m) for _, _, m in observer.get(topics.CONTROLLER_STATE)
                          if m.holding and stamp(m) > last_action)
            assert observer.wait_sim(hold_at + 1.0, timeout=60)
            ee = [(stamp(m), np.array([m.pose.position.x, m.pose.position.y, m.pose.position.z]))
                  for _, _, m in observer.get(topics.GT_EE_POSE)]
            launcher.poll()
            launcher.restart("policy")
            # The launcher starts a node that replaces a killed process with UDP alone (panda_common.dds:
            # the killed one's shared-memory port would otherwise be shared with it).
            restarted = launcher.running["policy"].proc
            # /proc/<pid>/environ read empty once under load, the process just started (it fills at its exec).
            assert wait_until(lambda: _environ(restarted.pid), timeout=10), "the restarted policy exited at once"
            assert b"FASTDDS_BUILTIN_TRANSPORTS=UDPv4" in _environ(restarted.pid)
            resumed_from = len(observer.get(topics.POLICY_ACTION))
            assert observer.wait_for(topics.POLICY_ACTION, resumed_from + 10, timeout=120), \
                (tmp_path / "log" / "policy.log").read_text()[-3000:]
            assert wait_until(lambda: not _last(observer, topics.CONTROLLER_STATE).holding, timeout=30)
    finally:
        observer.close()
    assert hold_at - last_action <= 0.1 + 0.002, "the controller must hold within 100 ms of the last action"
    held = [p for t, p in ee if hold_at <= t <= hold_at + 1.0]
    drift = max(np.linalg.norm(p - held[0]) for p in held)
    assert drift < 0.01, f"the arm drifted {drift * 100:.2f} cm while held"
