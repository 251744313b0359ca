"""bag_recorder over real DDS: SIGINT/SIGTERM finalize every message; SIGKILL loses at most ~1 s."""
from __future__ import annotations

import signal
import subprocess

import numpy as np
import pytest

from bags.reader import BagReader, TruncatedBagError
from bags.recorder_config import RecorderConfig
from ros_processes import REPORT_PROGRESS, executable, process, python_script, read_progress, wait_until

# A level per test: the config test below needs no node.

RATE = 500.0  # Hz per topic

# Publishes /joint_states (sensor QoS), /controller/state (status QoS), /policy/action (every 10th)
# and an unknown /test/chatter, numbered, once the recorder subscribed to all it should record.
PUBLISHER = r'''
import os, sys, time
import rclpy
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from msg_defs.msg import ControllerState, PolicyAction
sys.path.insert(0, {root!r})
from panda_common import topics
rate, count, progress, chatter = {rate}, {count}, {progress!r}, {chatter}
{report_progress}
rclpy.init()
n = Node("bag_test_publisher")
pubs = [n.create_publisher(JointState, topics.JOINT_STATES.name, topics.qos_for(topics.JOINT_STATES)),
        n.create_publisher(ControllerState, topics.CONTROLLER_STATE.name, topics.qos_for(topics.CONTROLLER_STATE)),
        n.create_publisher(PolicyAction, topics.POLICY_ACTION.name, topics.qos_for(topics.POLICY_ACTION))]
if chatter:
    pubs.append(n.create_publisher(String, "/test/chatter", qos_profile_sensor_data))
deadline = time.monotonic() + 30
while time.monotonic() < deadline and min(p.get_subscription_count() for p in pubs) == 0:
    time.sleep(0.02)
time.sleep(0.2)
js, cs, act, s = JointState(), ControllerState(), PolicyAction(), String()
js.position = [0.0] * 7; js.velocity = [0.0] * 7; act.action_space = "JV"; act.data = [0.0] * 7
t0 = time.monotonic()
for i in range(count):
    d = t0 + i / rate - time.monotonic()
    if d > 0:
        time.sleep(d)
    js.header.stamp.sec, js.header.stamp.nanosec = divmod(i * 2_000_000, 10**9)
    js.position[0] = float(i)
    pubs[0].publish(js)
    cs.header.stamp = js.header.stamp; cs.rejected_actions = i
    pubs[1].publish(cs)
    if i % 10 == 0:
        act.seq = i // 10
        pubs[2].publish(act)
    if chatter:
        s.data = str(i); pubs[3].publish(s)
    if i % 25 == 0:
        report_progress(progress, i + 1)
report_progress(progress, count)
time.sleep(1.0)
'''

GRAPH_TOPICS = "[/joint_states,/controller/state,/policy/action]"


def _publisher(tmp_path, count: int, chatter: bool = False):
    from ros_processes import ROOT
    progress = tmp_path / "progress"
    code = PUBLISHER.format(root=str(ROOT), rate=RATE, count=count, progress=str(progress), chatter=chatter,
                           report_progress=REPORT_PROGRESS)
    return progress, python_script(code)


def _recorder_args(bag, storage: str, topics: str) -> list[str]:
    return [executable("bag_recorder"), "--ros-args", "-p", f"output:={bag}", "-p", f"storage:={storage}",
            "-p", f"topics:={topics}"]


@pytest.mark.component
@pytest.mark.parametrize("storage, stop_signal, topics", [
    ("mcap", signal.SIGINT, GRAPH_TOPICS),
    ("sqlite3", signal.SIGTERM, "['*']"),
])
def test_stopped_recording_is_finalized_with_every_message(install_dir, tmp_path, storage, stop_signal, topics):
    bag = tmp_path / "bag"
    count = 1000
    chatter = topics == "['*']"
    progress, pub_args = _publisher(tmp_path, count, chatter)
    with process(_recorder_args(bag, storage, topics), tmp_path / "recorder.log") as rec:
        with process(pub_args, tmp_path / "publisher.log") as pub:
            assert wait_until(lambda: pub.poll() is not None, 60), "publisher did not finish"
            assert pub.returncode == 0, (tmp_path / "publisher.log").read_text()
        rec.send_signal(stop_signal)
        assert rec.wait(timeout=20) == 0, (tmp_path / "recorder.log").read_text()
    log = (tmp_path / "recorder.log").read_text()
    assert "closed" in log, log
    with BagReader(bag, repair=False) as reader:  # finalized: no repair needed
        js, ctrl, actions = reader.joint_states(), reader.controller_states(), reader.actions()
        np.testing.assert_array_equal(js.q[:, 0], np.arange(count))
        assert len(ctrl) == count
        np.testing.assert_array_equal(actions.seq, np.arange(count // 10))
        if chatter:
            got = sorted(int(m.data) for _, m in reader.messages("/test/chatter"))
            assert got == list(range(count))
        assert reader.topics["/joint_states"] == ("sensor_msgs/msg/JointState", count)
    if storage == "sqlite3":
        assert not (bag / "bag.db3-wal").exists()  # one self-contained .db3
    metadata = (bag / "metadata.yaml").read_text()
    assert "storage_identifier: " + storage in metadata and "type_description_hash" in metadata


@pytest.mark.component
@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_killed_recording_still_reads_up_to_the_last_second(install_dir, tmp_path, storage):
    bag = tmp_path / "bag"
    progress, pub_args = _publisher(tmp_path, 4000)
    with process(_recorder_args(bag, storage, GRAPH_TOPICS), tmp_path / "recorder.log") as rec:
        with process(pub_args, tmp_path / "publisher.log"):
            assert wait_until(lambda: read_progress(progress) >= 1500, 60), "publisher did not start"
            rec.send_signal(signal.SIGKILL)
            killed_at = read_progress(progress)
            rec.wait(timeout=10)
    with pytest.raises(TruncatedBagError, match="not closed"):
        BagReader(bag, repair=False)
    with BagReader(bag) as reader:  # repairs in place, then reads
        assert reader.recovered is not None
        js = reader.joint_states()
        ctrl = reader.controller_states()
    n = len(js)
    # Contiguous from the first message: nothing in the middle lost, only the tail.
    np.testing.assert_array_equal(js.q[:, 0], np.arange(n))
    lost = killed_at - n
    assert lost <= RATE * 1.0 + 50, f"lost {lost} of {killed_at} joint states (more than ~1 s)"
    assert n <= killed_at + 50
    assert abs(len(ctrl) - n) <= 50
    # The repaired bag is a plain rosbag2 now: readable again without repair.
    with BagReader(bag, repair=False) as again:
        assert again.message_count("/joint_states") == n


@pytest.mark.component
def test_bad_parameters_are_refused_with_the_reason(install_dir, tmp_path):
    result = subprocess.run([str(executable("bag_recorder")), "--ros-args", "-p", "storage:=zip",
                             "-p", "flush_period:=0.0", "-p", f"output:={tmp_path / 'b'}"],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 2 and "Traceback" not in result.stderr, result.stderr
    assert "storage must be one of" in result.stderr and "flush_period" in result.stderr
    assert not (tmp_path / "b").exists()


@pytest.mark.unit
def test_config_never_overwrites_and_needs_absolute_topics(tmp_path):
    (tmp_path / "old").mkdir()
    with pytest.raises(ValueError, match="exists already"):
        RecorderConfig(output=str(tmp_path / "old")).validate()
    with pytest.raises(ValueError, match="absolute"):
        RecorderConfig(output=str(tmp_path / "n"), topics=("joint_states",)).validate()
    assert RecorderConfig(topics=("*",)).validate().all_topics
    assert RecorderConfig().validate().output.startswith("bags/recordings/rosbag2_")
