"""Helpers for tests that run real node processes over DDS."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from contextlib import contextmanager
from pathlib import Path
from collections.abc import Iterable, Iterator

ROOT = Path(__file__).resolve().parent.parent
EXECUTABLE_DIR = ROOT / "install" / "panda_rl" / "lib" / "panda_rl"


def executable(name: str) -> Path:
    """Where `ros2 run panda_rl <name>` finds the executable."""
    return EXECUTABLE_DIR / name


@contextmanager
def process(args: list[str], log_path: Path | None = None, env: dict | None = None
            ) -> Iterator[subprocess.Popen]:
    """Start a process; on exit interrupt it (SIGINT), then kill it if it lingers."""
    out = open(log_path, "w") if log_path else subprocess.DEVNULL
    proc = subprocess.Popen([str(a) for a in args], stdout=out, stderr=subprocess.STDOUT,
                            env={**os.environ, **(env or {})})
    try:
        yield proc
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        if log_path:
            out.close()


def python_script(code: str) -> list[str]:
    return [sys.executable, "-c", code]


# The script side of a publisher's progress file, for the scripts tests run with python -c (they import os):
# report_progress(path, n) replaces the file atomically; the test reads it with read_progress.
REPORT_PROGRESS = """
def report_progress(path, n):
    with open(path + ".tmp", "w") as f:
        f.write(str(n))
    os.replace(path + ".tmp", path)
"""


def read_progress(path: Path) -> int:
    """The count a script last reported with report_progress (0 before its first report)."""
    try:
        return int(Path(path).read_text())
    except (FileNotFoundError, ValueError):
        return 0


def wait_until(predicate, timeout: float, period: float = 0.01) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(period)
    return predicate()


def unmatched(endpoints: Iterable) -> list[str]:
    """Topics of the test's own publishers without a matched subscription, and of its
    subscriptions without a matched publisher."""
    out = []
    for e in endpoints:
        count = e.get_subscription_count() if hasattr(e, "get_subscription_count") else e.get_publisher_count()
        if count == 0:
            out.append(e.topic_name)
    return out


def wait_for_discovery(endpoints: Iterable, timeout: float = 60.0, log: Path | None = None) -> None:
    """Until every one of the test's publishers and subscriptions is matched with the node's.

    DDS discovery is per endpoint and not symmetric: a node the others already hear may not be
    matched with the test's endpoint yet (seconds on a loaded host), and a message sent or
    expected before then is lost to the test. Tests call this once, before what they measure;
    ``log``: the node's log, shown on failure (a node that died is never discovered)."""
    endpoints = list(endpoints)
    if not wait_until(lambda: not unmatched(endpoints), timeout, period=0.05):
        raise AssertionError(f"not discovered within {timeout:g} s: {', '.join(unmatched(endpoints))}"
                             + (f"\n{log.read_text()}" if log is not None and log.is_file() else ""))
