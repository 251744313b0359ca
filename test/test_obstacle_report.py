"""The chapter-7 report's statistics over seeds (policy_node.obstacle.report) on hand-computed cases."""
import pytest

from panda_common.statistics import permutation_p_greater
from policy_node.obstacle.report import ablation_over_seeds, group_table, seed_comparison

pytestmark = pytest.mark.unit


def test_the_exact_permutation_p_counts_the_relabellings_at_least_as_extreme():
    # 3 against 3: 20 ways to choose which three are "a"; only the observed split has all three above.
    assert permutation_p_greater([60, 70, 80], [0, 10, 20]) == pytest.approx(1 / 20)
    # Identical groups: every relabelling is at least as extreme.
    assert permutation_p_greater([50, 50], [50, 50]) == pytest.approx(1.0)
    # a = {3, 4} vs {1, 2}: of the 6 splits, the observed one and none else reach a difference of 2.
    assert permutation_p_greater([3, 4], [1, 2]) == pytest.approx(1 / 6)
    # The other direction: the observed split is the least extreme of the six.
    assert permutation_p_greater([1, 2], [3, 4]) == pytest.approx(1.0)


def _rows_and_evals():
    rows, evals = [], []
    for mode, rates in (("RPL", (56, 60, 70)), ("VL", (0, 10, 4))):
        for seed, rate in enumerate(rates):
            name = f"{mode}_o1_s{seed}"
            rows.append({"run": name, "mode": mode, "obstacles": 1, "train_success_last20": 10.0})
            for latent, value in (("real", rate), ("shuffled", rate / 2)):
                evals.append({"name": name, "mode": mode, "n_obstacles": 1, "latent": latent,
                              "success_rate": float(value), "collision_rate": 5.0})
    return rows, evals


def test_the_seed_comparison_and_the_ablation_table_over_runs():
    rows, evals = _rows_and_evals()
    real = {e["name"]: e for e in evals if e["latent"] == "real"}
    table = group_table(rows, real)
    assert "| RPL | 1 | 3 | 10 ± 0 | 62 ± 6 | 56, 60, 70 |" in "\n".join(table)
    (line,) = [t for t in seed_comparison(rows, real) if t]
    assert "62 % vs 5 %" in line and "3 vs 3 runs" in line and "p = 0.050" in line
    ablation = "\n".join(ablation_over_seeds(evals))
    assert "| RPL | 1 | shuffled | 3 | 31 ± 3 (28, 30, 35) |" in ablation
    assert "| VL | 1 | real | 3 | 5 ± 4 (0, 10, 4) |" in ablation


def test_one_run_per_mode_gives_no_seed_level_comparison():
    rows, evals = _rows_and_evals()
    keep = {"RPL_o1_s0", "VL_o1_s0"}
    rows = [r for r in rows if r["run"] in keep]
    evals = [e for e in evals if e["name"] in keep]
    assert seed_comparison(rows, {e["name"]: e for e in evals if e["latent"] == "real"}) == []
    assert ablation_over_seeds(evals) == []


def test_mcnemar_exact_p_on_hand_computed_splits():
    from panda_common.statistics import mcnemar_exact_p

    assert mcnemar_exact_p(0, 0) == 1.0
    assert mcnemar_exact_p(5, 0) == pytest.approx(2 / 32)  # all five discordant pairs one way: 2 * 0.5^5
    assert mcnemar_exact_p(3, 3) == pytest.approx(1.0)
    assert mcnemar_exact_p(16, 5) == pytest.approx(mcnemar_exact_p(5, 16))


def test_the_ablation_table_pairs_each_latent_with_the_runs_own_episodes():
    from policy_node.obstacle.report import ablation_table

    ep = lambda seed, ok: {"seed": seed, "success": ok, "collision": False}  # noqa: E731
    real = [ep(k, k < 6) for k in range(8)]            # episodes 0-5 succeed
    shuffled = [ep(k, k in (0, 6)) for k in range(8)]  # 0 with both; 1-5 only real; 6 only shuffled
    base = {"name": "RPL_s0", "mode": "RPL", "n_obstacles": 1, "collision_rate": 0.0, "mean_return": 1.0}
    evals = [{**base, "latent": "real", "success_rate": 75.0, "episodes": real},
             {**base, "latent": "shuffled", "success_rate": 25.0, "episodes": shuffled}]
    table = "\n".join(ablation_table(evals))
    assert "| RPL_s0 | real | 75 | 0 | 1.0 | - | - |" in table
    assert f"| RPL_s0 | shuffled | 25 | 0 | 1.0 | 5 / 1 | {2 * (1 + 6) / 64:.3f} |" in table
