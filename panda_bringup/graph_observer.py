"""The observing node of an episode runner: an rclpy node in a context of its own beside a launched graph.

The episode runners (:mod:`panda_bringup.graph_episode`, :mod:`panda_bringup.lift_episode`,
:mod:`panda_bringup.franka_episode`) each subscribe to what they measure on :attr:`GraphObserver.node`,
start the graph with :meth:`GraphObserver.run`, which spins until their condition holds and fails
loudly when a node dies or time runs out, and stop everything with :meth:`GraphObserver.close`.
"""
from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any


class GraphObserver:
    def __init__(self, name: str) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node

        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = Node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def run(self, launcher: Any, done: Callable[[], bool], timeout: float,
            what: str | Callable[[], str] = "the episode", period: float = 0.05) -> float:
        """Start ``launcher``'s graph and spin until ``done()``; returns the wall seconds it took.

        Raises RuntimeError when a node of the graph exits or after ``timeout`` wall seconds (``what``,
        or what it returns, names what did not finish). The graph keeps running: :meth:`close` stops it."""
        start = time.monotonic()
        launcher.start()
        while True:
            self.executor.spin_once(timeout_sec=period)
            if not launcher.poll():
                raise RuntimeError(f"a node died: {launcher.exit_codes}; logs in {launcher.log_dir}")
            if done():
                return time.monotonic() - start
            if time.monotonic() - start > timeout:
                name = what() if callable(what) else what
                raise RuntimeError(f"{name} did not finish in {timeout:.0f} s; logs in {launcher.log_dir}")

    def spin_for(self, seconds: float, period: float = 0.05) -> None:
        """Go on taking messages for ``seconds`` (e.g. the last ones before the graph is stopped)."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=period)

    def close(self, launcher: Any) -> None:
        """Stop the graph, then the observer's node and context."""
        launcher.shutdown()
        self.executor.shutdown()
        self.node.destroy_node()
        self.context.try_shutdown()
