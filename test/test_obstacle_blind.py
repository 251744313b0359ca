"""The obstacle layouts, and the blind-policy study that says whether the task needs the camera.

The study predicts each scripted episode from one path without obstacles and MuJoCo's collision
check of that path against each episode's obstacles; here the same scripts run in the environment
itself, with the obstacles, and must give the same outcomes.
"""
import numpy as np
import pytest

from policy_node.obstacle.blind import BlindStudy, Script, script_family
from policy_node.obstacle.env import PandaObstacleEnv
from sim_bridge import obstacles
from sim_bridge.simulation import PandaSim

pytestmark = pytest.mark.unit

SEEDS = [1_000_000 + i for i in range(4)]


def _distance_to_segment(point, start, goal):
    axis = (goal - start) / np.linalg.norm(goal - start)
    rel = point - start
    return float(np.linalg.norm(rel - rel.dot(axis) * axis))


@pytest.mark.parametrize("layout", obstacles.LAYOUTS)
def test_the_first_obstacle_sits_where_its_layout_puts_it(layout):
    sim = PandaSim("obstacle", 0, n_obstacles=1, obstacle_layout=layout)
    for seed in range(30):
        episode = sim.reset(seed=seed)
        first = episode.extra["obstacles"][0]
        inner = float(np.min(first["size"]))
        d = _distance_to_segment(first["position"], episode.extra["start_tcp"], episode.goal)
        if layout == "centred":
            assert d <= 0.5 * inner + 1e-9
        else:
            assert inner - 1e-9 <= d <= inner + obstacles.OFFSET_RANGE[1] + 1e-9
    sim.close()


def test_an_unknown_layout_is_refused():
    with pytest.raises(ValueError, match="obstacle_layout"):
        PandaSim("obstacle", 0, obstacle_layout="sideways")
    with pytest.raises(ValueError, match="layout"):
        obstacles.sample_obstacles(np.random.default_rng(0), np.zeros(3), np.ones(3), 1, layout="sideways")


def _env_outcome(env, script, seed):
    env.reset(options={"episode_seed": seed})
    k, done = 0, False
    while not done:
        _, _, terminated, truncated, info = env.step(script.action(k))
        k, done = k + 1, terminated or truncated
    return bool(info["collision"]), bool(info["is_success"])


@pytest.mark.parametrize("layout", obstacles.LAYOUTS)
def test_the_studys_outcomes_are_the_environments(layout):
    family = script_family(0)
    scripts = [family[0], next(s for s in family if s.name == "joint 4 -0.5 for 60 steps")]
    study = BlindStudy(layout)
    env = PandaObstacleEnv(seed=0, encoder=study.env.encoder, latent_source=lambda k: np.zeros(study.env.latent_dim),
                           obstacle_layout=layout)
    outcomes = []
    for script in scripts:
        path = study.free_path(script)
        for seed in SEEDS:
            touched = study.collides(path, seed, study.obstacles(seed))
            predicted = (touched, (not touched) and path.success)
            assert _env_outcome(env, script, seed) == predicted, (layout, script.name, seed)
            outcomes.append(predicted)
    # Both kinds of outcome occur, so the comparison tested something.
    assert any(t for t, _ in outcomes) and any(s for _, s in outcomes)
    env.close()


def test_a_script_holds_its_pieces_then_zero():
    s = Script("two pieces", ((2, (1.0,) * 7), (1, (-0.5,) * 7)))
    assert [s.action(k)[0] for k in range(5)] == [1.0, 1.0, -0.5, 0.0, 0.0]
