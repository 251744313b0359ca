"""The 1 kHz message path without an executor: raw takes from one subscription, waited on alone.

With these rclpy wheels a general executor costs ~400–470 µs per ``spin_once`` even when idle
(SingleThreadedExecutor), and deserializing a JointState into a Python message costs tens of
microseconds more. The 1 kHz streams (the sim bridge's torque commands, the controller's joint
states) are therefore taken here: a subscription that no executor sees (it is not registered in
the node's entity lists, so the node's executor never takes from it), taken as raw CDR bytes
(decoded by :mod:`panda_common.raw_cdr`) and waited on with a wait set that holds only it. One
thread owns a :class:`RawTake`; everything else of the node stays on its executor.

On the wire nothing changes: the subscription is the node's own (same rcl node, topic, type and
QoS), so the graph shows it under the node as any other.
"""
from __future__ import annotations

import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import threading

    from rclpy.node import Node
    from rclpy.qos import QoSProfile

# The GIL switch interval of a process with a hot-path thread: a waking thread waits for the GIL up
# to one interval while another thread runs Python (CPython's default, 5 ms, is five 1 kHz periods).
SWITCH_INTERVAL = 2e-4


def locked(lock: threading.Lock, callback: Callable[..., None]) -> Callable[..., None]:
    """``callback`` run under ``lock``: the executor's callbacks of a node whose hot-path thread shares its state."""
    def run(*args) -> None:
        with lock:
            callback(*args)
    return run


class RawTake:
    """A raw subscription owned by one thread: ``take()`` without waiting, ``wait(timeout)`` for the next.

    ``poll``: ``wait`` tries ``take()`` in a loop (yielding the GIL between tries) instead of sleeping
    on the wait set. A thread woken from a wait set on this machine answers a 1 kHz message
    late often enough to miss its millisecond; a polling one answers at once, at the cost of a
    core spent polling (the issue's two-process prototype: 0 of 8,000 round trips over 1 ms polled,
    5.4 % blocking)."""

    def __init__(self, node: Node, msg_type: type, topic: str, qos: QoSProfile, poll: bool = False) -> None:
        from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
        from rclpy.type_support import check_is_valid_msg_type

        check_is_valid_msg_type(msg_type)
        self.msg_type = msg_type
        self.topic = node.resolve_topic_name(topic)
        with node.handle:
            self._sub = _rclpy.Subscription(node.handle, msg_type, self.topic, qos.get_c_qos_profile())
        self._waitset = _rclpy.WaitSet(1, 0, 0, 0, 0, 0, node.context.handle)
        self.poll = bool(poll)
        self.taken = 0
        self.source_ns = 0  # the publisher's wall-clock stamp (ns) of the message taken last

    def take(self) -> bytes | None:
        """The oldest queued message as CDR bytes, or None if none is queued."""
        with self._sub:
            got = self._sub.take_message(self.msg_type, True)
        if got is None:
            return None
        self.taken += 1
        self.source_ns = got[1]["source_timestamp"]
        return got[0]

    def wait(self, timeout: float) -> bytes | None:
        """The next message, waiting up to ``timeout`` seconds for one (None if none came)."""
        data = self.take()
        if data is not None:
            return data
        deadline = time.monotonic() + timeout
        if self.poll:
            while time.monotonic() < deadline:
                time.sleep(0)  # lets the process's other threads have the GIL between tries
                data = self.take()
                if data is not None:
                    return data
            return None
        while True:
            remaining = deadline - time.monotonic()
            if remaining <= 0.0:
                return None
            self._waitset.clear_entities()
            with self._sub:
                self._waitset.add_subscription(self._sub)
                self._waitset.wait(int(remaining * 1e9))
            data = self.take()
            if data is not None:
                return data

    def publisher_count(self) -> int:
        with self._sub:
            return self._sub.get_publisher_count()

    def destroy(self) -> None:
        """Before the node is destroyed (the node does not know this subscription)."""
        self._waitset.destroy_when_not_in_use()
        self._sub.destroy_when_not_in_use()


class TakeThread:
    """A thread of a node that waits on one :class:`RawTake`, decodes each message and hands it on.

    ``decode(bytes)`` raises ValueError on a malformed message, which goes to ``on_error(error)``
    instead; both ``on_message(decoded)`` and ``on_error`` run under ``lock``, the lock the node's
    executor callbacks take too. ``stop()`` ends the thread and destroys the subscription.

    With ``drain``, every queued message is taken before any is handed on, and ``on_message(decoded,
    newest)`` learns whether it is the newest: a node acting on the latest state only (older ones are
    steps the sim has gone past) still sees each of them.
    """

    def __init__(self, take: RawTake, decode: Callable[[bytes], Any], on_message: Callable[..., None],
                 on_error: Callable[[ValueError], None], lock: threading.Lock, name: str,
                 drain: bool = False) -> None:
        import threading

        self.take = take
        self._decode, self._on_message, self._on_error, self._lock = decode, on_message, on_error, lock
        self._drain = drain
        self._running = False
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)

    def start(self) -> None:
        self._running = True
        self._thread.start()

    def stop(self) -> None:
        self._running = False
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)
        self.take.destroy()

    def _run(self) -> None:
        while self._running:
            data = self.take.wait(0.05)
            if data is None:
                continue
            batch = [data]
            while self._drain and (more := self.take.take()) is not None:
                batch.append(more)
            for k, raw in enumerate(batch):
                try:
                    decoded = self._decode(raw)
                except ValueError as error:
                    with self._lock:
                        self._on_error(error)
                    continue
                with self._lock:
                    if self._drain:
                        self._on_message(decoded, k == len(batch) - 1)
                    else:
                        self._on_message(decoded)
