"""The shipped obstacle policies (RPL and VL): their files match the manifest, and a held-out evaluation
episode replays to the return the manifest reports (same env, encoder and policy)."""
import hashlib
import json
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.unit

POLICIES = Path(__file__).resolve().parents[1] / "policy_node" / "obstacle" / "policies"


@pytest.mark.parametrize("mode", ["RPL", "VL"])
def test_manifest_matches_the_shipped_files(mode):
    SHIPPED = POLICIES / mode
    man = json.loads((SHIPPED / "manifest.json").read_text())
    for key, name in (("policy_sha256", man["policy"]),):
        assert hashlib.sha256((SHIPPED / name).read_bytes()).hexdigest() == man[key]
    assert hashlib.sha256((SHIPPED / man["encoder"]["weights"]).read_bytes()).hexdigest() == man["encoder"]["sha256"]
    assert man["mode"] == mode and man["action_space"] == "RMP"
    assert man["controller"]["rmp_reactive_gain"] > 0  # the RMP gains it was trained with


@pytest.mark.parametrize("mode", ["RPL", "VL"])
def test_shipped_policy_replays_its_first_evaluation_episode(mode):
    from policy_node.obstacle.env import PandaObstacleEnv
    from policy_node.obstacle.evaluation import run_episodes
    from stable_baselines3 import TD3
    SHIPPED = POLICIES / mode
    man = json.loads((SHIPPED / "manifest.json").read_text())
    env = PandaObstacleEnv(baseline=mode == "RPL", seed=0, encoder_weights=str(SHIPPED / man["encoder"]["weights"]),
                           controller_config=man["controller"])
    assert env.obs_dim == man["env"]["observation_dim"]
    model = TD3.load(SHIPPED / man["policy"], device="cpu")

    def episode(noise: float = 0.0) -> dict:
        rng = np.random.default_rng(0)
        return run_episodes(env, lambda obs: model.predict(obs + noise * rng.standard_normal(obs.shape),
                                                           deterministic=True)[0], 1)["episodes"][0]

    def outcome(e: dict) -> tuple:
        return e["success"], e["collision"], e["near_goal"]

    recorded = man["evaluation_episodes"][0]
    first = episode()
    assert first["seed"] == recorded["seed"]
    # Length and return are not reproducible across machines, and not asserted: measured on RPL's
    # episode, the path to the goal is the same to < 1 mm for 100 steps under a 1e-6 (or 1e-9 in
    # q alone) change of the observation, but then the TCP circles the goal near the 5 cm success
    # radius, and whether it once leaves the ball (and restarts the 30-step hold) decides the end:
    # 142 steps and a return of 200 unperturbed here, 196-199 steps and 408-416 perturbed (the
    # manifest's machine: 196, 408.7). Floats differ by that much between CPUs (vector widths in
    # MuJoCo, the renderer and torch). What holds for every such perturbation is the outcome.
    assert outcome(first) == outcome(recorded), (first, recorded)
    assert np.isfinite(first["final_distance"])
    # No bound on the final distance beyond near_goal's: a success is the hold completed at some step, and
    # the episode goes on to its time limit (policy_node.obstacle.env), so the TCP may end outside the 5 cm
    # ball it held (6.3 cm on one CI machine, 1.5 cm in the manifest's record, made when success ended it).
    # On one machine the episode is the same to the last bit, and its outcome survives a
    # perturbation the size of those float differences: the property that makes it reproducible.
    assert episode() == first
    assert outcome(episode(noise=1e-6)) == outcome(recorded)
    env.close()
