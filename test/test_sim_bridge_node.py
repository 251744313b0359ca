"""The sim_bridge node over real DDS: topics, lockstep determinism, bad commands, watchdog, reset."""
from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

from geometry_msgs.msg import PointStamped, PoseStamped
from msg_defs.msg import BridgeStatus, EpisodeEvent, JointTorqueCommand
from msg_defs.srv import ResetEpisode
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import CameraInfo, Image, JointState

from ros_processes import executable, process, wait_for_discovery
from panda_common import topics
from sim_bridge.camera import camera_model
from sim_bridge.simulation import PandaSim

pytestmark = pytest.mark.component


@pytest.fixture(scope="module", autouse=True)
def ros():
    rclpy.init()
    yield
    rclpy.shutdown()


def bridge_args(**params):
    args = [executable("sim_bridge"), "--ros-args"]
    for key, value in params.items():
        args += ["-p", f"{key}:={value}"]
    return args


class Driver:
    """A controller stand-in: answers each joint state with the torque ``command(step)``."""

    def __init__(self, command=None, answer=True):
        self.node = Node(f"sim_bridge_test_driver_{time.monotonic_ns()}")
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self.command = command or (lambda step: [0.0] * 7)
        self.answer = answer
        self.states: dict[int, tuple] = {}
        self.received: dict[str, list] = {k: [] for k in ("image", "info", "clock", "ee", "object", "goal", "event")}
        self.status: BridgeStatus | None = None
        self.pub = self.node.create_publisher(JointTorqueCommand, topics.TORQUE_COMMAND.name,
                                              topics.qos_for(topics.TORQUE_COMMAND))
        self.endpoints = [self.pub, self.node.create_subscription(JointState, topics.JOINT_STATES.name, self._on_state,
                                                                  topics.qos_for(topics.JOINT_STATES))]
        for key, msg_type, topic in (("image", Image, topics.CAMERA_IMAGE), ("info", CameraInfo, topics.CAMERA_INFO),
                                     ("clock", Clock, topics.CLOCK_TOPIC), ("ee", PoseStamped, topics.GT_EE_POSE),
                                     ("object", PoseStamped, topics.GT_OBJECT_POSE), ("goal", PointStamped, topics.GOAL),
                                     ("event", EpisodeEvent, topics.EPISODE_EVENTS)):
            self.endpoints.append(self.node.create_subscription(
                msg_type, topic.name, lambda m, k=key: self.received[k].append(m), topics.qos_for(topic)))
        self.endpoints.append(self.node.create_subscription(
            BridgeStatus, topics.BRIDGE_STATUS.name, lambda m: setattr(self, "status", m),
            topics.qos_for(topics.BRIDGE_STATUS)))
        self.reset_client = self.node.create_client(ResetEpisode, topics.RESET_SERVICE)

    def discover(self, log: Path) -> None:
        """Until the bridge is matched with every endpoint of the driver: what the bridge sends before
        then is lost to the test, though the bridge runs."""
        wait_for_discovery(self.endpoints, 60.0, log)

    def _on_state(self, msg):
        ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        step = round(ns / 1e6)
        self.states[step] = (tuple(msg.name), np.array(msg.position), np.array(msg.velocity), np.array(msg.effort))
        if self.answer:
            self.send(self.command(step), msg.header.stamp)

    def send(self, effort, stamp=None):
        cmd = JointTorqueCommand()
        if stamp is not None:
            cmd.header.stamp = stamp
        cmd.effort = [float(v) for v in effort]
        self.pub.publish(cmd)

    def spin_until(self, predicate, timeout):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline and not predicate():
            self.executor.spin_once(timeout_sec=0.01)
        return predicate()

    def spin_for(self, seconds):
        self.spin_until(lambda: False, seconds)

    def events(self, name):
        return [e for e in self.received["event"] if e.event == name]

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()


def test_topics_types_rates_and_camera_images_show_the_box(tmp_path):
    with process(bridge_args(task="push", seed=4, camera_rate=30.0), tmp_path / "bridge.log") as proc:
        driver = Driver()
        driver.discover(tmp_path / "bridge.log")
        assert driver.spin_until(lambda: len(driver.states) > 1500 and len(driver.received["image"]) > 5, 60), \
            (tmp_path / "bridge.log").read_text()
        driver.spin_until(lambda: driver.status is not None, 5)
        assert proc.poll() is None
        steps = max(driver.states)
        name, q, qd, effort = driver.states[steps]
        assert name == tuple(f"panda_joint{i}" for i in range(1, 8)) and len(q) == len(qd) == len(effort) == 7
        # One joint state and one clock tick per 1 ms step (keep-last QoS may drop some).
        assert len(driver.states) > 0.9 * steps and len(driver.received["clock"]) > 0.5 * steps
        # Camera at 30 Hz of simulated time, frame j at step floor(j 1000 / 30) (the 60 Hz policy grid
        # of training, not every 33 steps), ground truth at 100 Hz.
        sim_time = steps * 1e-3
        assert 0.5 * 30 * sim_time < len(driver.received["image"]) <= 30 * sim_time + 2
        frame_steps = {round((m.header.stamp.sec * 1e9 + m.header.stamp.nanosec) / 1e6) for m in driver.received["image"]}
        assert frame_steps <= {(j * 1000) // 30 for j in range(int(30 * sim_time) + 2)}, sorted(frame_steps)[:10]
        assert any(s % 33 for s in frame_steps)
        assert 0.8 * 100 * sim_time < len(driver.received["ee"]) <= 100 * sim_time + 2
        assert driver.received["object"] and driver.received["goal"]
        assert driver.status.steps > 0.8 * steps and driver.status.task == "push"
        image, info = driver.received["image"][-1], driver.received["info"][-1]
        assert (image.width, image.height, image.encoding) == (128, 128, "rgb8")
        # The box appears where its ground-truth pose projects with the published K and the core's camera pose.
        stamp = image.header.stamp
        box = min(driver.received["object"], key=lambda m: abs((m.header.stamp.sec - stamp.sec) * 1e9
                                                              + m.header.stamp.nanosec - stamp.nanosec)).pose.position
        sim = PandaSim("push", 4)
        cam = camera_model(sim.model, sim.data, 128, 128)
        assert np.allclose(np.array(info.k).reshape(3, 3), cam.K)
        u, v = cam.project(np.array([box.x, box.y, box.z]))[0]
        pixels = np.frombuffer(bytes(image.data), np.uint8).reshape(128, 128, 3).astype(int)
        wood = (pixels[..., 0] > pixels[..., 2] + 40) & (pixels[..., 0] < 200)
        ys, xs = np.nonzero(wood)
        assert wood.sum() > 20 and abs(xs.mean() - u) < 3 and abs(ys.mean() - v) < 3
        driver.close()


def _trajectory(tmp_path, tag):
    def command(step):
        return [2.0 * math.sin(0.02 * step), 1.0, -1.0, 0.5 * math.cos(0.01 * step), 0.2, -0.2, 0.1]
    with process(bridge_args(task="obstacle", profile="gap", seed=7, camera_rate=0.0,
                             lockstep_require_stamp=True), tmp_path / f"bridge_{tag}.log"):
        driver = Driver(command)
        driver.discover(tmp_path / f"bridge_{tag}.log")
        assert driver.spin_until(lambda: len(driver.states) > 400, 60)
        driver.answer = False
        driver.spin_for(0.2)
        driver.close()
        return np.array([driver.states[k][1] for k in range(1, 401) if k in driver.states]), \
            sorted(driver.states)[:401]


def test_lockstep_runs_are_bit_identical(tmp_path):
    a, steps_a = _trajectory(tmp_path, "a")
    b, steps_b = _trajectory(tmp_path, "b")
    assert len(a) == len(b) > 350 and steps_a == steps_b
    assert np.array_equal(a, b)
    assert np.max(np.abs(a[-1] - a[0])) > 1e-3  # the arm really moved


def test_bad_commands_are_rejected_watchdog_brakes_and_releases_and_node_keeps_running(tmp_path):
    log = tmp_path / "bridge.log"
    bad = {"nan": [math.nan] + [0.0] * 6, "inf": [math.inf] * 7, "short": [0.0] * 6}
    with process(bridge_args(task="reach", camera_rate=0.0, watchdog_period=0.02), log) as proc:
        kind = {"mode": "good"}
        driver = Driver(lambda step: bad["nan"] if kind["mode"] == "bad" else [0.5, 0, 0, 0, 0, 0, 0])
        driver.discover(log)
        assert driver.spin_until(lambda: len(driver.states) > 100, 60)
        # A single bad command of each kind: rejected, logged, never applied.
        driver.answer = False
        for effort in bad.values():
            driver.send(effort)
            driver.spin_for(0.05)
        # Bytes that are no JointTorqueCommand (the bridge takes its commands raw): rejected and
        # reported, nothing applied or stepped on; the bridge republishes its state and goes on.
        for garbage in (b"\x00\x01\x00\x00\x01", b"\x00\x01\x00\x00" + b"\xff" * 40):
            driver.pub.publish(garbage)
            driver.spin_for(0.05)
        driver.answer = True
        driver.send([0.5, 0, 0, 0, 0, 0, 0])
        assert driver.spin_until(lambda: driver.status is not None and driver.status.commands_rejected >= 3, 10)
        assert driver.spin_until(lambda: len([e for e in driver.events("rejected_command")
                                              if e.detail.startswith("malformed")]) == 2, 10)
        assert not driver.events("watchdog_brake")
        # 40 ms of nothing but bad commands: the watchdog brakes (lockstep still steps on each).
        kind["mode"] = "bad"
        assert driver.spin_until(lambda: driver.events("watchdog_brake"), 20)
        assert driver.spin_until(lambda: driver.status.braking, 5)
        kind["mode"] = "good"
        assert driver.spin_until(lambda: driver.events("watchdog_release"), 20)
        assert driver.spin_until(lambda: not driver.status.braking and driver.status.watchdog_trips == 1, 5)
        assert driver.events("rejected_command")
        steps = max(driver.states)
        assert driver.spin_until(lambda: max(driver.states) > steps + 100, 20)
        assert proc.poll() is None
        # Reset: a bad task is refused, a good one answered with the goal; the node keeps going.
        assert driver.reset_client.wait_for_service(timeout_sec=10)
        for task, ok in (("fly", False), ("obstacle", True)):
            future = driver.reset_client.call_async(ResetEpisode.Request(task=task, seed=5))
            assert driver.spin_until(future.done, 30)
            assert future.result().success is ok, future.result().message
        assert driver.spin_until(lambda: driver.events("reset"), 5)
        goal = future.result().goal
        assert np.allclose([goal.x, goal.y, goal.z], PandaSim("obstacle", 5).goal)
        driver.close()
    text = log.read_text()
    assert "rejected torque command" in text and "non-finite" in text and "expected 7 joint torques" in text
    assert "torque command rejected: " in text and "2 malformed" in text


def test_realtime_mode_holds_commands_and_brakes_when_they_stop(tmp_path):
    # A watchdog of 0.25 s: this Python driver, on a loaded host, can fall 20 ms (the default) behind
    # the bridge's wall-clock loop and be braked for it before it has gone silent.
    args = bridge_args(task="reach", mode="realtime", camera_rate=0.0, watchdog_period=0.25)
    with process(args, tmp_path / "bridge.log") as proc:
        driver = Driver()
        driver.discover(tmp_path / "bridge.log")
        assert driver.spin_until(lambda: driver.status is not None and driver.status.commands_applied > 200, 60)
        assert driver.status.mode == "realtime" and not driver.status.braking
        brakes = len(driver.events("watchdog_brake"))
        driver.answer = False  # the controller goes silent
        assert driver.spin_until(lambda: len(driver.events("watchdog_brake")) > brakes, 10)
        first = driver.status.steps
        assert driver.spin_until(lambda: driver.status.steps > first + 200, 10)  # time goes on without commands
        assert driver.status.commands_late > 0
        driver.answer = True
        assert driver.spin_until(lambda: driver.events("watchdog_release"), 10)
        assert proc.poll() is None
        driver.close()
