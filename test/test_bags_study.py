"""The study's tables and plots (the graph runs themselves are the graph tests' and the demo's)."""
import csv
import json
import math

import pytest

from panda_bringup.study import SpaceResult, markdown, shipped_spaces, write_reports

pytestmark = pytest.mark.unit


def _results():
    ran = SpaceResult("reach", "JV", 400_000, 100.0, 1.5, episodes=2, sr_gap=50.0, acc_gap_cm=3.0, ecv_pct=2.0,
                      nte=0.02, ote_rad=0.003, ote_cm=0.5, bags=["a", "b"])
    failed = SpaceResult("reach", "JT", 40_000, 4.0, 19.0, errors=["seed 0: a node died"])
    return [ran, failed]


def test_the_table_has_every_space_and_names_failed_runs():
    text = markdown(_results(), "reach", "gap", 2)
    assert "| JV | 400 k | 100 | 50 | 3.0 | 2.0 | 0.020 | 0.0030 | 0.50 |" in text
    assert "| JT | 40 k | 4 | – |" in text
    assert "JT seed 0: a node died" in text
    assert "| SR gap [%] | ACC gap [cm] |" in text


def test_the_table_names_the_robot_and_the_policy_delay():
    text = markdown(_results(), "reach", "gap_harsh", 2, action_delay=1)
    assert "| SR gap_harsh [%] | ACC gap_harsh [cm] |" in text
    assert "on `gap_harsh`" in text and "each action 1 policy step(s) after its decision" in text
    assert "after its decision" not in markdown(_results(), "reach", "gap", 2)


def test_reports_are_written_with_nan_as_empty_json(tmp_path):
    paths = write_reports(_results(), "reach", "gap", 2, tmp_path)
    assert {p.name for p in paths} == {"reach_study.md", "reach_study.csv", "reach_study.json", "reach_ote.png",
                                       "reach_nte_vs_sr.png"}
    assert all(p.stat().st_size > 0 for p in paths)
    rows = list(csv.DictReader(open(tmp_path / "reach_study.csv")))
    assert [r["action_space"] for r in rows] == ["JV", "JT"]
    data = json.loads((tmp_path / "reach_study.json").read_text())
    assert data[1]["sr_gap"] is None and math.isclose(data[0]["ote_rad"], 0.003)


def test_the_shipped_reach_policies_are_found():
    assert "JV" in shipped_spaces("reach")


def test_sim_success_evaluates_the_policy_as_it_was_trained(monkeypatch):
    """Control rate, safety layer and episode count come from the shipped policy's policy.json."""
    import stable_baselines3
    import policy_node.evaluation
    from panda_bringup.study import sim_success
    from policy_node.policy_store import policy_dir, read_policy_info

    calls = []

    def fake_evaluate(model, task, space, **kwargs):
        calls.append(kwargs)
        return {"success_rate": 50.0, "acc_cm_mean": 2.0}

    monkeypatch.setattr(stable_baselines3.PPO, "load", staticmethod(lambda *a, **k: None))
    monkeypatch.setattr(policy_node.evaluation, "evaluate", fake_evaluate)
    for space in ("JV", "CV"):
        info = read_policy_info(policy_dir("push", space) / "model.zip")
        assert sim_success("push", space) == (50.0, 2.0, int(info["steps"]))
        assert calls[-1]["safety"] == bool(info.get("safety_layer", False))
        assert calls[-1]["control_hz"] == info["control_hz"]
        assert calls[-1]["push_episodes"] == info["evaluation"]["episodes"]
