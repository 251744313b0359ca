"""Clean shutdown: SIGINT and SIGTERM of every node, and of the graph launcher, while messages flow.

Each must end with exit code 0 and print no ``Traceback`` and no ``FATAL`` line: a node that
publishes from a callback into a context already shut down prints
``[FATAL] Exception in 'subscriptions' callback`` and a traceback.
"""
from __future__ import annotations

import os
import re
import signal
import time
from pathlib import Path

import pytest

from panda_bringup.graph_launcher import GraphLauncher, NodeSpec
from panda_bringup.graph_profiles import PROFILES, default_params_file, load_params, run_params, write_params
from ros_processes import process, wait_until
from panda_common.paths import executable

pytestmark = pytest.mark.system

# The push graph (sim_bridge, controller, policy, thor_tracker) with bag_recorder, plus the
# encoder on the same camera stream: every node executable at once, each with traffic.
NODES = ("sim_bridge", "controller", "policy", "thor_tracker", "vae_encoder", "bag_recorder")
START_TIMEOUT = 180.0  # torch, MuJoCo and DDS start-up on a loaded two-core machine
STOP_TIMEOUT = 20.0
BAD = re.compile(r"Traceback|FATAL")


def _params(tmp_path: Path) -> Path:
    params = run_params(PROFILES["push"], load_params(default_params_file("push")), seed=0,
                        bag=tmp_path / "bag")
    params["vae_encoder"] = {**load_params(default_params_file("obstacle"))["vae_encoder"], "use_sim_time": True}
    return write_params(params, tmp_path / "params.yaml")


def _clean(text: str) -> bool:
    return BAD.search(text) is None


def _wait_for_traffic(log: Path, procs, timeout: float) -> bool:
    """Until the policy publishes actions (joint states, the tracked box and /clock reach it) or one
    of ``procs`` has exited."""
    def ready() -> bool:
        if any(p.poll() is not None for p in procs):
            return True
        return log.is_file() and "publishing actions" in log.read_text(errors="replace")
    return wait_until(ready, timeout, period=0.2) and all(p.poll() is None for p in procs)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_every_node_stops_cleanly(tmp_path, sig):
    params_file = _params(tmp_path)
    launcher = GraphLauncher([NodeSpec(name, [str(executable(name))]) for name in NODES], params_file,
                             tmp_path / "log", echo=None)
    launcher.start()
    try:
        procs = {name: run.proc for name, run in launcher.running.items()}
        assert _wait_for_traffic(launcher.log_dir / "policy.log", procs.values(), START_TIMEOUT), \
            f"no action within {START_TIMEOUT:.0f} s; exit codes {({n: p.poll() for n, p in procs.items()})}"
        time.sleep(2.0)
        assert all(p.poll() is None for p in procs.values()), f"a node died before the signal: {launcher.exit_codes}"
        for proc in procs.values():
            os.killpg(proc.pid, sig)
        deadline = time.monotonic() + STOP_TIMEOUT
        for name, proc in procs.items():
            # A hung node's log ends with the stacks run_node's faulthandler dumps 3 s into its teardown.
            assert wait_until(lambda p=proc: p.poll() is not None, max(0.0, deadline - time.monotonic())), \
                f"{name} still runs {STOP_TIMEOUT:.0f} s after {sig.name}:\n" \
                + (launcher.log_dir / f"{name}.log").read_text(errors="replace")[-6000:]
        launcher.poll()
    finally:
        launcher.shutdown()
    logs = {name: (launcher.log_dir / f"{name}.log").read_text(errors="replace") for name in NODES}
    for name in NODES:
        assert launcher.exit_codes[name] == [0], f"{name} exited {launcher.exit_codes[name]}:\n{logs[name][-3000:]}"
        assert _clean(logs[name]), f"{name} after {sig.name}:\n{logs[name][-3000:]}"
    # Their last words show that messages flowed up to the signal.
    assert int(re.search(r"\[controller\] (\d+) ticks", logs["controller"]).group(1)) > 0
    assert int(re.search(r"\[policy\] published (\d+) actions", logs["policy"]).group(1)) > 0


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_graph_launcher_stops_cleanly(tmp_path, sig):
    out = tmp_path / "graph.out"
    with process([executable("graph"), "--profile", "reach", "--log-dir", tmp_path / "log"], out,
                 env={"PYTHONUNBUFFERED": "1"}) as proc:
        assert _wait_for_traffic(out, [proc], START_TIMEOUT), out.read_text(errors="replace")[-3000:]
        time.sleep(2.0)
        proc.send_signal(sig)
        assert wait_until(lambda: proc.poll() is not None, STOP_TIMEOUT), f"graph still runs after {sig.name}"
    text = out.read_text(errors="replace")
    assert proc.returncode == 0, text[-3000:]
    assert _clean(text), text[-3000:]
    for name in PROFILES["reach"].nodes:
        assert f"[launcher] {name}: exited with code 0" in text, text[-3000:]
