"""Helpers of the graph tests (no tests here): a running graph and an rclpy observer of it."""
from __future__ import annotations

import argparse
import os
import threading
import time
from collections import defaultdict
from contextlib import contextmanager
from pathlib import Path
from collections.abc import Iterator

import pytest

from policy_node.policy_store import POLICY_ROOT, policy_dir
from panda_common import topics
from panda_bringup.graph_cli import build_launcher

# To run these tests against a policy that is not shipped yet, point this at a policy tree.
POLICY_ROOT_ENV = "PANDA_RL_GRAPH_POLICY_ROOT"


def policy_path(task: str) -> Path:
    """The JV policy the graph runs; a test that needs it fails without it (a skip would hide a lost artefact)."""
    root = Path(os.environ.get(POLICY_ROOT_ENV, POLICY_ROOT))
    path = policy_dir(task, "JV", root) / "model.zip"
    if not path.is_file():
        pytest.fail(f"no shipped {task} JV policy at {path}")
    return path


def graph_params(tmp_path: Path, profile: str, overrides: dict[str, dict]) -> Path:
    """The profile's params file with some parameters changed."""
    from panda_bringup.graph_profiles import default_params_file, load_params, write_params
    params = load_params(default_params_file(profile))
    for node, values in overrides.items():
        params.setdefault(node, {}).update(values)
    return write_params(params, tmp_path / f"graph_{profile}.yaml")


@contextmanager
def running_graph(tmp_path: Path, profile: str, overrides: dict[str, dict], seed: int = 0,
                  sim_profile: str | None = None, record: Path | None = None,
                  without: tuple[str, ...] = (), mode: str | None = None) -> Iterator:
    args = argparse.Namespace(profile=profile, params=graph_params(tmp_path, profile, overrides),
                              on_exit="stop", max_restarts=0, seed=seed, sim_profile=sim_profile,
                              record=record, log_dir=tmp_path / "log", without=without, mode=mode)
    launcher = build_launcher(args, echo=None)
    launcher.start()
    try:
        yield launcher
    finally:
        launcher.shutdown()


class _RawStream:
    """One observed topic: a raw subscription drained by its own thread (no executor, no decoding).

    A Python executor in the test process cannot follow a 1 kHz stream on a loaded 2-core host
    (its per-message cost is several hundred microseconds, and the KEEP_LAST queue then overruns);
    a raw take costs tens. Messages are decoded when a test reads them."""

    def __init__(self, node, msg_type, name: str, qos, on_raw) -> None:
        from panda_common.hot_path import RawTake
        self.topic_name = name
        self.take = RawTake(node, msg_type, name, qos)
        self._on_raw = on_raw
        self._running = True
        self.thread = threading.Thread(target=self._run, name=f"observe {name}", daemon=True)
        self.thread.start()

    def get_publisher_count(self) -> int:
        return self.take.publisher_count()

    def _run(self) -> None:
        while self._running:
            data = self.take.wait(0.05)
            while data is not None:
                self._on_raw(data, self.take.source_ns)
                data = self.take.take()

    def stop(self) -> None:
        self._running = False
        self.thread.join(timeout=2.0)
        self.take.destroy()


class Observer:
    """Subscribes graph topics in this process; keeps (sim time at receipt, receipt time, message) per topic."""

    def __init__(self, watched: list[topics.Topic]) -> None:
        import rclpy
        from rclpy.node import Node
        from rclpy.qos import HistoryPolicy, QoSProfile
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = Node("graph_test_observer", context=self.context)
        self._raw: dict[str, list] = defaultdict(list)
        self._source_ns: dict[str, list[int]] = defaultdict(list)  # the publishers' wall-clock stamps
        self._decoded: dict[str, list] = defaultdict(list)
        self._types: dict[str, type] = {}
        self.sim_time = 0.0
        self.lock = threading.Lock()
        self.subscriptions = {}
        for topic in watched + [topics.CLOCK_TOPIC]:
            qos = topics.qos_for(topic)
            # A deep queue so that a stalled drain thread loses no 1 kHz message either.
            qos = QoSProfile(depth=5000, history=HistoryPolicy.KEEP_LAST, reliability=qos.reliability,
                             durability=qos.durability)
            self._types[topic.name] = _msg_type(topic.type)
            self.subscriptions[topic.name] = _RawStream(
                self.node, self._types[topic.name], topic.name, qos,
                lambda data, source_ns, n=topic.name: self._on(n, data, source_ns))

    def _on(self, name: str, data: bytes, source_ns: int = 0) -> None:
        if name == topics.CLOCK_TOPIC.name:
            from rclpy.serialization import deserialize_message
            clock = deserialize_message(data, self._types[name]).clock
            with self.lock:
                self.sim_time = clock.sec + clock.nanosec * 1e-9
        with self.lock:
            self._raw[name].append((self.sim_time, time.monotonic(), data))
            self._source_ns[name].append(source_ns)

    def published_after(self, topic: topics.Topic, wall_ns: int) -> int:
        """How many messages of ``topic`` received so far their publisher sent after ``wall_ns``
        (``time.time_ns()``): what a node did, whatever the lag of this process's delivery."""
        with self.lock:
            return sum(1 for ns in self._source_ns[topic.name] if ns > wall_ns)

    def discover(self, timeout: float = 120.0) -> float:
        """Until every watched topic has a publisher matched with this observer; the sim time then.

        The graph's nodes may hear each other while this process is not matched yet (discovery is
        per endpoint): what it would observe before then is not there to assert on."""
        from ros_processes import wait_for_discovery
        wait_for_discovery(self.subscriptions.values(), timeout)
        ticks = self.count(topics.CLOCK_TOPIC)
        assert self.wait_for(topics.CLOCK_TOPIC, ticks + 1, timeout), "no /clock after discovery"
        return self.now()

    def first_action(self, timeout: float) -> float:
        """The stamp of the policy's first action (seq 0), which starts the episode the test follows."""
        assert self.wait_for(topics.POLICY_ACTION, 1, timeout), f"no action within {timeout:g} s"
        first = self.get(topics.POLICY_ACTION)[0][2]
        if first.seq == 0:
            return stamp(first)
        # This process matched the policy's publisher after its first actions (discovery is per
        # endpoint and took up to a few hundred ms here): from its first action on the policy acts
        # on the 60 Hz grid, step k at floor(k 1000 / 60) ms, so seq k places seq 0 exactly.
        from panda_common.sim_clock import PHYSICS_HZ, boundary
        return (round(stamp(first) * PHYSICS_HZ) - boundary(first.seq, 60)) / PHYSICS_HZ

    def get(self, topic: topics.Topic) -> list:
        """Every message of ``topic`` received so far, decoded, as (sim time, receipt time, message)."""
        from rclpy.serialization import deserialize_message
        with self.lock:
            start = len(self._decoded[topic.name])
            raw = self._raw[topic.name][start:]
        decoded = [(t_sim, t_mono, deserialize_message(data, self._types[topic.name])) for t_sim, t_mono, data in raw]
        with self.lock:
            done = self._decoded[topic.name]
            if len(done) == start:  # else another reader decoded the same messages meanwhile
                done.extend(decoded)
            return list(done)

    def count(self, topic: topics.Topic) -> int:
        with self.lock:
            return len(self._raw[topic.name])

    def now(self) -> float:
        with self.lock:
            return self.sim_time

    def wait_sim(self, t: float, timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.now() >= t:
                return True
            time.sleep(0.05)
        return False

    def wait_for(self, topic: topics.Topic, count: int, timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.count(topic) >= count:
                return True
            time.sleep(0.05)
        return False

    def close(self) -> None:
        for stream in self.subscriptions.values():
            stream.stop()
        self.node.destroy_node()
        self.context.try_shutdown()


def _msg_type(name: str):
    import importlib
    package, _, cls = name.split("/")
    return getattr(importlib.import_module(f"{package}.msg"), cls)


def stamp(msg) -> float:
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def sim_rate(messages: list, t0: float, t1: float) -> float:
    """Messages per second of simulated time whose header stamps lie in [t0, t1), each stamp once
    (a loaded lockstep graph may deliver a message twice; the stamp is the sim instant it stands for)."""
    n = len({stamp(m) for _, _, m in messages if t0 <= stamp(m) < t1})
    return n / (t1 - t0)


def seq_rate(messages: list, t0: float, t1: float) -> float:
    """Published messages per second of simulated time in [t0, t1), from their ``seq`` numbers: what the
    publisher sent, though a CPU-starved observer may not have taken in every one."""
    inside = sorted((stamp(m), m.seq) for _, _, m in messages if t0 <= stamp(m) < t1)
    (ta, sa), (tb, sb) = inside[0], inside[-1]
    return (sb - sa) / (tb - ta)
