"""clas.layer_trace: the safety layer's per-joint state, read off the controllers of a lifting episode."""
from __future__ import annotations

import json

import numpy as np
import pytest

from clas.decentralised import DEFAULT_POLICY_DIR
from clas.layer_trace import main
from panda_common import panda_limits

pytestmark = pytest.mark.unit


def test_the_trace_records_each_arm_at_the_chosen_steps_within_the_limits(tmp_path):
    out = tmp_path / "trace.json"
    assert main(["--policy-dir", str(DEFAULT_POLICY_DIR), "--seed", "20000", "--steps", "4", "--every", "2",
                 "--out", str(out)]) == 0
    record = json.loads(out.read_text())
    rows = record["rows"]
    assert [(r["step"], r["arm"]) for r in rows] == [(2, 0), (2, 1), (4, 0), (4, 1)]
    span = panda_limits.Q_MAX - panda_limits.Q_MIN
    for r in rows:
        to_lower, to_upper = np.array(r["q_to_lower_limit"]), np.array(r["q_to_upper_limit"])
        np.testing.assert_allclose(to_lower + to_upper, span, atol=1e-3)
        # The commanded position (the measured one plus its lead) is within the limits.
        q_cmd = panda_limits.Q_MIN + to_lower + np.array(r["command_lead"])
        assert np.all(q_cmd >= panda_limits.Q_MIN - 1e-3) and np.all(q_cmd <= panda_limits.Q_MAX + 1e-3)
        assert np.all(np.array(r["command_to_limit"]) >= -1e-3)
    assert record["command"].startswith("python -m clas.layer_trace")
