"""bag_replay over real DDS: every message back on its topic, in order, with /clock from the bag."""
from __future__ import annotations

import subprocess
import threading

import numpy as np
import pytest

from bags.durable_writer import DurableWriter
from bags.replay import ReplayConfig, schedule
from bags.typestore import typestore
from ros_processes import executable, process, wait_until
from panda_common import topics

# A level per test: the schedule test below needs no node.

START_NS = 1_700_000_000 * 10**9
COUNT = 40
PERIOD_NS = 10_000_000


@pytest.fixture()
def bag(tmp_path):
    T = typestore().types
    path = tmp_path / "small"
    empty = np.zeros(0)
    with DurableWriter(path) as w:
        conn = w.add_connection(topics.CONTROLLER_STATE.name, topics.CONTROLLER_STATE.type)
        for i in range(COUNT):
            ns = START_NS + i * PERIOD_NS
            header = T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=0, nanosec=i), frame_id="")
            msg = T["msg_defs/msg/ControllerState"](
                header=header, action_space="JV", q_desired=empty, qd_desired=empty, tracking_error=empty, effort=empty,
                ecv=False, velocity_violation=False, acceleration_violation=False, jerk_violation=False,
                nte=0.0, safety_layer_enabled=True, holding=False, joint_state_stale=False,
                rejected_actions=i, loop_period=0.0, compute_time=0.0)
            w.serialize_and_write(conn, ns, msg)
    return path


@pytest.mark.component
def test_replay_publishes_every_message_in_order_with_the_bag_clock(install_dir, bag, tmp_path):
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rosgraph_msgs.msg import Clock

    from msg_defs.msg import ControllerState

    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node("replay_listener", context=context)
    states, clocks = [], []
    node.create_subscription(ControllerState, topics.CONTROLLER_STATE.name,
                             lambda m: states.append(m.rejected_actions), topics.qos_for(topics.CONTROLLER_STATE))
    # Every tick is wanted here, not the latest: a deeper history than the topic's keep-last 1.
    clock_qos = topics.qos_for(topics.CLOCK_TOPIC)
    clock_qos.depth = 100
    node.create_subscription(Clock, topics.CLOCK_TOPIC.name,
                             lambda m: clocks.append(m.clock.sec * 10**9 + m.clock.nanosec), clock_qos)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    spinning = threading.Thread(target=lambda: executor.spin(), daemon=True)
    spinning.start()
    try:
        args = [executable("bag_replay"), "--ros-args", "-p", f"bag:={bag}", "-p", "rate:=4.0",
                "-p", "clock:=true", "-p", "wait_for_subscribers:=20.0"]
        with process(args, tmp_path / "replay.log") as replay:
            assert wait_until(lambda: replay.poll() is not None, 60)
            assert replay.returncode == 0, (tmp_path / "replay.log").read_text()
        assert wait_until(lambda: len(states) == COUNT, 5), states
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=context)
    assert states == list(range(COUNT))
    assert clocks and clocks[0] == START_NS
    assert clocks == sorted(clocks) and clocks[-1] <= START_NS + (COUNT - 1) * PERIOD_NS
    assert "published 40 of 40" in (tmp_path / "replay.log").read_text()


@pytest.mark.unit
def test_schedule_divides_recorded_timing_by_the_rate():
    plan = list(schedule([("/a", 5_000_000_000, b"x"), ("/b", 5_500_000_000, b"y"), ("/a", 7_000_000_000, b"z")],
                         rate=2.0))
    assert [p.at for p in plan] == [0.0, 0.25, 1.0]
    assert [p.topic for p in plan] == ["/a", "/b", "/a"] and plan[2].data == b"z"


@pytest.mark.component
def test_bad_parameters_are_refused_with_the_reason(install_dir, tmp_path):
    with pytest.raises(ValueError, match="rate must be > 0"):
        ReplayConfig(bag=str(tmp_path), rate=0.0).validate()
    result = subprocess.run([str(executable("bag_replay")), "--ros-args", "-p", f"bag:={tmp_path / 'none'}"],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 2 and "Traceback" not in result.stderr, result.stderr
    assert "is not a directory" in result.stderr
