"""Shared test setup: a private ROS domain per run, the source tree on the path."""
from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))
if str(ROOT / "test") not in sys.path:
    sys.path.insert(0, str(ROOT / "test"))

# A unique domain per test run so that parallel runs never see each other's
# topics; discovery stays on this machine.
os.environ.setdefault("ROS_DOMAIN_ID", str(1 + os.getpid() % 100))
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
os.environ.setdefault("MUJOCO_GL", "egl")


@pytest.fixture(scope="session")
def install_dir() -> Path:
    path = ROOT / "install"
    if not (path / "setup.bash").is_file():
        pytest.fail("no colcon install: run the tests through ./run.sh test")
    return path
