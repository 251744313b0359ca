"""The shipped obstacle policies (RPL and VL): their files match the manifest, and a held-out evaluation
episode replays to the return the manifest reports (same env, encoder and policy)."""
import hashlib
import json
from pathlib import Path

import numpy as np
import pytest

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
    from policy_node.obstacle.per_td3 import PERTD3
    SHIPPED = POLICIES / mode
    man = json.loads((SHIPPED / "manifest.json").read_text())
    env = PandaObstacleEnv(baseline=mode == "RPL", seed=0, encoder_weights=str(SHIPPED / man["encoder"]["weights"]),
                           controller_config=man["controller"])
    assert env.obs_dim == man["env"]["observation_dim"]
    model = PERTD3.load(SHIPPED / man["policy"], device="cpu")
    result = run_episodes(env, lambda obs: model.predict(obs, deterministic=True)[0], 1)
    recorded = man["evaluation_episodes"][0]
    episode = result["episodes"][0]
    assert episode["seed"] == recorded["seed"] and episode["length"] == recorded["length"]
    # Not to the last digit: on another machine (2026-12-15: an AVX-512 Xeon, a fresh venv) the same
    # files gave 65.08 for the recorded 66.93; float differences in the rendered images, the
    # encoder and the contacts grow over 300 steps. The outcome and the length must not change.
    assert episode["return"] == pytest.approx(recorded["return"], rel=0.05)
    assert episode["collision"] == recorded["collision"] and episode["success"] == recorded["success"]
    assert np.isfinite(episode["final_distance"])
