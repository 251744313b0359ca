"""Experiment R2's study (cure.r2): the curve statistics on hand-computed cases, the study on a local Ray
giving the table of the same runs trained one by one, and runs that have not reached the budget compared
at the evaluation step every run has reached. Tiny preset (20 env steps an episode)."""
from __future__ import annotations

import json

import pytest

from cure import r2, train

pytestmark = pytest.mark.unit

TASK, STEPS = "reacher_easy", 120
STUDY = ["--task", TASK, "--preset", "tiny", "--seeds", "0", "1", "--eval-every", "40"]
ALGOS = {"sac_ae": "sac_ae", "cure": "cure"}


def test_area_under_the_curve_is_the_curves_mean_return():
    assert r2.area_under_curve([(0, 0.0), (10, 10.0)]) == pytest.approx(5.0)
    # Uneven spacing: 20 steps at a mean of 1, 10 steps at a mean of 4 -> (20 + 40) / 30.
    assert r2.area_under_curve([(0, 0.0), (20, 2.0), (30, 6.0)]) == pytest.approx(2.0)
    assert r2.area_under_curve([(5, 3.0)]) == 3.0


def test_the_common_budget_is_the_last_evaluation_every_run_has_reached():
    curves = {"a": [(20, 1.0), (40, 2.0), (80, 3.0)], "b": [(20, 0.0), (40, 1.0)], "c": [(20, 0.0), (40, 0.0), (80, 1.0)]}
    assert r2.common_budget(curves) == 40
    assert r2.common_budget({**curves, "d": []}) is None
    summary = r2.summarise({"x": {0: curves["a"], 1: curves["c"]}}, 40)["x"]
    assert summary["seeds"][0] == {"final_return": 2.0, "auc_mean_return": 1.5, "evaluations": 2}
    assert summary["final_return"] == {"mean": 1.0, "std": 1.0, "seeds": 2}


def _train(run, algo: str, seed: int, steps: int) -> None:
    assert train.main(["--algo", algo, "--task", TASK, "--preset", "tiny", "--seed", str(seed), "--steps", str(steps),
                       "--eval-every", "40", "--threads", "1", "--no-progress", "--run-dir", str(run)]) == 0


def test_the_r2_study_on_ray_gives_the_table_of_its_runs_one_by_one(tmp_path, one_torch_thread):
    one, ray = tmp_path / "one_by_one", tmp_path / "ray"
    for seed in (0, 1):
        for algo, name in ALGOS.items():
            _train(one / TASK / f"seed{seed}" / name, algo, seed, STEPS)
    assert r2.main([*STUDY, "--steps", str(STEPS), "--runs", str(one), "--no-train", "--out", str(tmp_path / "one")]) == 0
    assert r2.main([*STUDY, "--steps", str(STEPS), "--runs", str(ray), "--num-cpus", "2",
                    "--out", str(tmp_path / "ray")]) == 0
    by_hand, on_ray = (json.loads((tmp_path / f"{k}.json").read_text()) for k in ("one", "ray"))
    assert by_hand["common_budget"] == on_ray["common_budget"] == STEPS
    assert by_hand["curves"] == on_ray["curves"] and by_hand["summary"] == on_ray["summary"]
    assert len(on_ray["curves"]["cure"]["1"]) >= 3
    for suffix in (".md", ".csv", ".png"):
        assert (tmp_path / "ray").with_suffix(suffix).is_file()


def test_a_run_short_of_the_budget_sets_the_common_budget_and_is_listed(tmp_path, one_torch_thread):
    runs = tmp_path / "runs"
    for seed in (0, 1):
        for algo, name in ALGOS.items():
            _train(runs / TASK / f"seed{seed}" / name, algo, seed, 60 if (seed, algo) == (1, "cure") else STEPS)
    assert r2.main([*STUDY, "--steps", str(STEPS), "--runs", str(runs), "--no-train", "--out", str(tmp_path / "t")]) == 0
    study = json.loads((tmp_path / "t.json").read_text())
    assert study["common_budget"] == 40  # the short run's last evaluation (at 20 and 40 env steps)
    short = study["runs"]["cure/seed1"]
    assert short["finished"] is False and short["evaluated_env_steps"] == 40
    assert all(r["finished"] for key, r in study["runs"].items() if key != "cure/seed1")
    for method in ALGOS:
        for row in study["summary"][method]["seeds"].values():
            assert row["evaluations"] == 2  # only what every run has: the evaluations at 20 and 40
    assert "not finished" in (tmp_path / "t.md").read_text()
