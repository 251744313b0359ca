"""Shared test setup: a private ROS domain per run, the source tree on the path."""
from __future__ import annotations

import os
import random
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))
if str(ROOT / "test") not in sys.path:
    sys.path.insert(0, str(ROOT / "test"))

# Domains of their own per test run so that parallel runs do not see each
# other's topics (drawn from 1..101, the range safe on Linux); discovery stays
# on this machine. Each test module then moves to the next domain (below), so
# a participant a test killed with SIGKILL cannot disturb the next module.
_FIRST_DOMAIN = int(os.environ.get("ROS_DOMAIN_ID") or random.SystemRandom().randint(1, 101))
os.environ["ROS_DOMAIN_ID"] = str(_FIRST_DOMAIN)
_module_count = 0
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
os.environ.setdefault("MUJOCO_GL", "egl")


@pytest.fixture(scope="session")
def install_dir() -> Path:
    path = ROOT / "install"
    if not (path / "setup.bash").is_file():
        pytest.fail("no colcon install: run the tests through ./run.sh test")
    return path


@pytest.fixture(autouse=True, scope="module")
def ros_domain_per_module():
    """Every test module in its own ROS domain (children inherit it through os.environ)."""
    global _module_count
    os.environ["ROS_DOMAIN_ID"] = str(1 + (_FIRST_DOMAIN - 1 + _module_count) % 101)
    _module_count += 1
    yield


# Tests that observe real node processes over DDS from this pytest process.
# Seen here (about one whole-suite run in three, on a quiet machine): the
# test's own in-process subscription sometimes receives nothing from a node
# that the other nodes hear, and in lockstep a CPU-starved policy node can miss
# 60 Hz steps of sim time. Until those are fixed (open problems in the README),
# a failed test of these modules is retried twice; its assertions are unchanged
# and a failure that repeats still fails the run.
DDS_TEST_MODULES = {
    "test_bags_recorder", "test_bags_replay", "test_controller_node", "test_custom_message_ipc",
    "test_graph_faults", "test_graph_integration", "test_policy_node", "test_sim_bridge_node",
    "test_thor_node", "test_vae_node",
}


def pytest_collection_modifyitems(config, items):
    for item in items:
        if item.module.__name__.split(".")[-1] in DDS_TEST_MODULES:
            item.add_marker(pytest.mark.flaky(reruns=2, reruns_delay=1))
