"""Learning curves over seeds (policy_node.curves) and the chapter-7 figures built on them."""
from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from policy_node.curves import band, binned_curves

pytestmark = pytest.mark.unit


def test_each_run_is_averaged_per_bin_and_an_empty_bin_is_nan():
    runs = [(np.array([10.0, 20.0, 60.0]), np.array([1.0, 3.0, 5.0])),  # bins [0, 50) and [50, 100]
            (np.array([70.0, 90.0]), np.array([2.0, 4.0]))]
    centres, per_run = binned_curves(runs, budget=100, bins=2)
    assert np.allclose(centres, [25.0, 75.0])
    assert np.allclose(per_run[0], [2.0, 5.0])
    assert np.isnan(per_run[1, 0]) and per_run[1, 1] == pytest.approx(3.0)


def test_the_band_is_mean_and_std_over_the_runs_that_have_the_bin():
    runs = [(np.array([10.0, 60.0]), np.array([1.0, 5.0])), (np.array([70.0]), np.array([3.0]))]
    _, mean, std = band(runs, budget=100, bins=2)
    assert mean[0] == pytest.approx(1.0) and std[0] == pytest.approx(0.0)  # one run has the first bin
    assert mean[1] == pytest.approx(4.0) and std[1] == pytest.approx(1.0)


def _fake_run(path, mode: str, seed: int, steps: int = 1000) -> None:
    from policy_node.obstacle.training import TERMS
    path.mkdir()
    (path / "train.json").write_text(json.dumps({"config": {"mode": mode, "seed": seed, "n_obstacles": 1},
                                                 "steps": steps, "wall_time_s": 1.0}))
    rng = np.random.default_rng(seed)
    with open(path / "episodes.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["timesteps", "return", "length", "success", "collision", "final_distance",
                    *(f"r_{t}" for t in TERMS)])
        for k in range(1, 21):
            w.writerow([50 * k, rng.normal(), 50, int(k > 10), 0, 0.1, *rng.normal(size=len(TERMS))])


def test_the_chapter_7_figures_group_runs_by_mode_over_seeds(tmp_path):
    from policy_node.obstacle.report import group_runs, seed_band_pngs
    runs = []
    for mode in ("RPL", "VL"):
        for seed in (0, 1):
            runs.append(tmp_path / f"{mode}_s{seed}")
            _fake_run(runs[-1], mode, seed)
    groups = group_runs(runs)
    assert list(groups) == ["RPL, 1 obstacle(s)", "VL, 1 obstacle(s)"]
    other = tmp_path / "RPL_o1_offset_large_cuboid+sphere_s0"
    _fake_run(other, "RPL", 0)
    record = json.loads((other / "train.json").read_text())
    record["config"] |= {"obstacle_layout": "offset_large", "obstacle_shapes": ["cuboid", "sphere"]}
    (other / "train.json").write_text(json.dumps(record))
    assert "RPL, 1 obstacle(s), offset_large, cuboid+sphere" in group_runs([*runs, other])
    assert [len(v) for v in groups.values()] == [2, 2]
    paths = seed_band_pngs(runs, tmp_path)
    assert [p.name for p in paths] == ["training_bands.png", "reward_terms.png"]
    assert all(p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for p in paths)
