"""Obstacle shapes for chapter 7's unseen-shape test: train on two kinds, test on the third."""
from __future__ import annotations

import json

import numpy as np
import pytest

from sim_bridge.obstacles import KINDS, check_shapes, sample_obstacles
from sim_bridge.simulation import PandaSim

pytestmark = pytest.mark.unit

START, GOAL = np.array([0.3, 0.0, 0.45]), np.array([0.65, 0.0, 0.20])


def test_all_kinds_draw_exactly_what_the_default_draws():
    placed = 0
    for seed in range(20):
        a = sample_obstacles(np.random.default_rng(seed), START, GOAL, 3)
        b = sample_obstacles(np.random.default_rng(seed), START, GOAL, 3, shapes=("cylinder", "cuboid", "sphere"))
        assert (a is None) == (b is None)
        if a is not None:
            placed += 1
            for o, p in zip(a, b):
                assert o.kind == p.kind and np.array_equal(o.position, p.position) and np.array_equal(o.size, p.size)
    assert placed >= 10


def test_a_subset_draws_only_its_kinds_and_bad_subsets_are_refused():
    sim = PandaSim("obstacle", seed=0, n_obstacles=3, obstacle_shapes=("sphere", "cylinder"))
    seen = set()
    for seed in range(15):
        sim.reset(seed=seed)
        seen |= {o["kind"] for o in sim.obstacles()}
    sim.close()
    assert seen == {"sphere", "cylinder"}
    assert check_shapes(["sphere", "cuboid"]) == ("cuboid", "sphere")  # KINDS' order
    for bad in ([], ["cube"], ["sphere", "torus"]):
        with pytest.raises(ValueError, match="obstacle shapes"):
            check_shapes(bad)
    with pytest.raises(ValueError, match="obstacle shapes"):
        PandaSim("obstacle", seed=0, obstacle_shapes=("cone",))


def test_run_names_show_a_shape_subset_and_keep_the_old_names_otherwise():
    from policy_node.obstacle.cli import run_name
    assert run_name("RPL", 1, "centred", 0) == "RPL_o1_s0"
    assert run_name("VL", 1, "offset_large", 2, KINDS) == "VL_o1_offset_large_s2"
    assert run_name("RPL", 1, "centred", 3, ("sphere", "cuboid")) == "RPL_o1_cuboid+sphere_s3"


def test_a_run_is_evaluated_on_its_training_shapes_unless_told_otherwise(tmp_path):
    from policy_node.obstacle.evaluation import evaluate_run
    from policy_node.obstacle.training import ObstacleTrainConfig, train
    with pytest.raises(ValueError, match="obstacle shapes"):
        ObstacleTrainConfig(obstacle_shapes=("cube",))
    run = tmp_path / "RPL_two_shapes"
    train(ObstacleTrainConfig(mode="RPL", total_steps=120, learning_starts=100, encoder_weights="fresh", eval_every=0,
                              obstacle_shapes=("cuboid", "sphere")), run)
    assert json.loads((run / "train.json").read_text())["config"]["obstacle_shapes"] == ["cuboid", "sphere"]
    own = evaluate_run(run, n_episodes=1)[0]
    unseen = evaluate_run(run, n_episodes=1, obstacle_shapes=("cylinder",))[0]
    assert own["obstacle_shapes"] == ["cuboid", "sphere"] and own["training_shapes"] == ["cuboid", "sphere"]
    assert unseen["obstacle_shapes"] == ["cylinder"] and unseen["training_shapes"] == ["cuboid", "sphere"]
