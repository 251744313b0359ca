"""Evaluation outcomes by the first obstacle's place (policy_node.obstacle.breakdown): the sectors, the
geometry re-drawn from the seeds as the environment draws it, and the counts."""
import numpy as np
import pytest

from policy_node.obstacle.breakdown import breakdown, episode_geometry, sector

pytestmark = pytest.mark.unit


def test_sectors_are_the_quadrants_about_the_axes():
    assert sector(0.0, -0.05) == "below" and sector(0.0, 0.05) == "above"
    assert sector(0.05, 0.0) == "side +" and sector(-0.05, 0.0) == "side −"
    assert sector(0.05, 0.049) == "side +" and sector(0.049, 0.05) == "above"


def test_the_geometry_is_the_first_obstacle_the_environment_draws_for_the_seed():
    from policy_node.obstacle.env import PandaObstacleEnv
    from sim_bridge.obstacles import path_coordinates
    from sim_bridge.simulation import OBSTACLE_GOAL

    seeds = [1_000_000, 1_000_001, 1_000_002]
    geometry = episode_geometry(seeds, "offset_large")
    env = PandaObstacleEnv(n_obstacles=1, seed=0, encoder_weights="fresh", obstacle_layout="offset_large")
    try:
        for seed in seeds:
            _, info = env.reset(options={"episode_seed": seed})
            first = info["obstacles"][0]
            g = geometry[seed]
            assert g["kind"] == first["kind"]
            expected = path_coordinates(first["position"], env.sim.tcp_position(), OBSTACLE_GOAL)
            np.testing.assert_allclose([g["along"], g["side"], g["up"]], expected, atol=1e-9)
            assert g["sector"] == sector(g["side"], g["up"])
            # offset_large: the first obstacle's centre is off the path by more than its own size.
            assert np.hypot(g["side"], g["up"]) > 0.04
    finally:
        env.close()


def test_outcomes_are_counted_per_run_and_pooled_per_mode():
    geometry = {1: {"sector": "below", "kind": "sphere"}, 2: {"sector": "above", "kind": "sphere"},
                3: {"sector": "above", "kind": "cuboid"}}
    ep = lambda seed, ok: {"seed": seed, "success": ok, "collision": not ok}  # noqa: E731
    evals = [{"name": "RPL_s0", "mode": "RPL", "n_obstacles": 1, "latent": "real",
              "episodes": [ep(1, True), ep(2, False), ep(3, True)]},
             {"name": "RPL_s1", "mode": "RPL", "n_obstacles": 1, "latent": "real",
              "episodes": [ep(1, True), ep(2, True), ep(3, False)]},
             {"name": "RPL_s1", "mode": "RPL", "n_obstacles": 1, "latent": "zero",
              "episodes": [ep(1, False), ep(2, False), ep(3, False)]}]
    rows = {(r["scope"], r["group"], r["key"]): r for r in breakdown(evals, geometry)}
    assert rows[("RPL_s0", "sector", "above")] == {"scope": "RPL_s0", "group": "sector", "key": "above",
                                                   "episodes": 2, "success": 50.0, "collision": 50.0}
    pooled = rows[("RPL, 1 obstacle(s), all runs", "sector", "below")]
    assert pooled["episodes"] == 2 and pooled["success"] == 100.0  # the zero-latent evaluation left out
    assert rows[("RPL, 1 obstacle(s), all runs", "kind", "sphere")]["success"] == 75.0
    assert rows[("RPL_s0", "sector", "side +")]["episodes"] == 0
