"""The ``main()`` every node of the graph shares: arguments, rclpy start, configuration errors, spin, teardown.

A node executable takes no arguments of its own but ``--help`` (everything else is ROS's,
after ``--ros-args``). A configuration error (the node's constructor raising one of
``config_errors``) prints ``<name>: configuration error: ...`` to stderr and exits with 2;
SIGINT, SIGTERM and an external shutdown end the spin cleanly (exit 0). rclpy's own signal
handlers are off: they shut the context down at once, while the executor may still run a
callback that then publishes into the dead context (a ``[FATAL] Exception in 'subscriptions'
callback`` on every Ctrl-C). Here a signal only ends the loop; the node is destroyed and the
context shut down after the last callback has returned. The executor spins with
``spin_once`` in a loop: ``EventsExecutor.spin()`` of these rclpy wheels delivers no
subscription callbacks (measured), ``spin_once`` does, with the same low latency. After the
explicit teardown (the node's last word, ``destroy_node``, the context's shutdown) the process
ends with ``os._exit``: Python's own finalization would garbage-collect what is left of rclpy
and DDS, and a node's exit once hung there (or in the teardown) past the launcher's 5 s.
"""
from __future__ import annotations

import faulthandler
import os
import signal
import sys
import threading
from collections.abc import Callable
from typing import TYPE_CHECKING

from panda_common.dds import clean_stale_shm, use_transports

if TYPE_CHECKING:
    from types import FrameType

    from rclpy.executors import Executor
    from rclpy.node import Node

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
TEARDOWN_DUMP_S = 3.0


def stop_on_signals() -> threading.Event:
    """An event that the first SIGINT or SIGTERM sets; a second one has its default effect.

    The second one is for a node that hangs in a callback: Ctrl-C twice kills it.
    """
    stop = threading.Event()

    def handler(signum: int, frame: FrameType | None) -> None:
        stop.set()
        for sig in STOP_SIGNALS:
            signal.signal(sig, signal.SIG_DFL)

    for sig in STOP_SIGNALS:
        signal.signal(sig, handler)
    return stop


def run_node(name: str, usage: str, argv: list[str] | None, make_node: Callable[[], object],
             config_errors: tuple[type[BaseException], ...] = (ValueError,),
             executor_for: Callable[[object], object] | None = None,
             on_exit: Callable[[object], None] | None = None,
             on_start: Callable[[object], None] | None = None,
             body: Callable[[object, threading.Event], None] | None = None,
             exit_process: bool = True, switch_interval: float | None = None,
             transports: str = "node") -> int:
    """Run one node until shutdown; returns the exit code.

    ``make_node``: builds the rclpy node (after ``rclpy.init``). ``executor_for(node)``: the
    executor (default: ``EventsExecutor``, the lowest latency here). ``on_exit(node)``: a last
    word (counters, stopping the node's threads, closing a file) before the node is destroyed; after
    an external shutdown the context is gone by then, so it should print rather than log.
    ``on_start(node)``: runs once the node is in its executor, before the first spin (threads that
    must not run before construction has finished). ``body(node, stop)``: for a node that does a
    job and exits rather than serves: it runs instead of the spin and should return soon after
    ``stop`` is set; no executor is made. ``exit_process``: end the process with the exit code once
    the node is torn down (the default for a node executable); False returns the code instead.
    ``switch_interval``: the process's GIL switch interval (s; see ``panda_common.hot_path``).
    ``transports``: the Fast DDS profile to load ("node", or "recorder" for bag_recorder's deeper port;
    :mod:`panda_common.dds`).
    """
    args = list(sys.argv[1:] if argv is None else argv)
    own = args[:args.index("--ros-args")] if "--ros-args" in args else args
    if "-h" in own or "--help" in own:
        print(usage)
        return 0
    if own:
        print(f"{name}: unknown arguments {own}\n{usage}", file=sys.stderr)
        return 2

    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.experimental import EventsExecutor
    from rclpy.signals import SignalHandlerOptions

    if switch_interval is not None:
        sys.setswitchinterval(switch_interval)
    use_transports(transports)
    if transports == "recorder":
        # Fast DDS reopens a port file an earlier process left with that process's capacity and
        # healthy-check timeout, not the recorder profile's (panda_common.dds.clean_stale_shm).
        removed = clean_stale_shm()
        if removed:
            print(f"{name}: removed {removed} shared-memory files no live process holds", file=sys.stderr, flush=True)
    rclpy.init(args=[name, *args], signal_handler_options=SignalHandlerOptions.NO)
    stop = stop_on_signals()
    node = None
    code = 0
    try:
        try:
            node = make_node()
        except config_errors as error:
            print(f"{name}: configuration error: {error}", file=sys.stderr, flush=True)
            code = 2
        else:
            if body is not None:
                body(node, stop)
            else:
                _spin(node, stop, executor_for, on_start, EventsExecutor)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        # A teardown that hangs says where (the launcher kills a node that has not stopped in 5 s).
        faulthandler.dump_traceback_later(TEARDOWN_DUMP_S, exit=False)
        if node is not None:
            if on_exit is not None:
                on_exit(node)
            node.destroy_node()
        rclpy.try_shutdown()
    if exit_process:
        # Everything the node owns is closed by now. Python's own finalization then garbage-collects
        # what is left of rclpy and the DDS participant, and with these wheels that once hung a
        # policy node's exit past the launcher's 5 s (CI, a SIGTERM stop): the process ends here.
        faulthandler.cancel_dump_traceback_later()
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    return code


def _spin(node: Node, stop: threading.Event, executor_for: Callable[[Node], Executor] | None,
          on_start: Callable[[Node], None] | None, default_executor: Callable[[], Executor]) -> None:
    import rclpy

    executor = executor_for(node) if executor_for is not None else default_executor()
    executor.add_node(node)
    try:
        if on_start is not None:
            on_start(node)
        # Python runs the signal handler between calls: spin in short slices.
        while not stop.is_set() and rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    finally:
        executor.shutdown()
