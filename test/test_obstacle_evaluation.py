"""The latent ablations of obstacle_eval (issue #25): each on the same held-out episodes, with the
latents they promise."""
import numpy as np
import pytest

from policy_node.obstacle.env import PandaObstacleEnv
from policy_node.obstacle.evaluation import evaluate_with_latents
from policy_node.obstacle.latent import fresh_encoder

pytestmark = pytest.mark.unit


def test_zero_shuffled_and_fresh_latents_on_the_same_episodes():
    encoders = {None: fresh_encoder(seed=1), "fresh": fresh_encoder(seed=0)}

    def make_env(override):
        return PandaObstacleEnv(seed=0, baseline=True, encoder=encoders[override], max_episode_steps=6)

    current: list[np.ndarray] = []

    def act(obs):
        # The latent segment of s_r (policy_node.obstacle.env): what the policy was shown this step.
        current.append(obs[20:36].copy())
        return np.zeros(7)

    results = evaluate_with_latents(make_env, act, 3, ("real", "zero", "shuffled", "fresh"))
    assert [r["latent"] for r in results] == ["real", "zero", "shuffled", "fresh"]
    assert all([e["seed"] for e in r["episodes"]] == [1_000_000, 1_000_001, 1_000_002] for r in results)
    # 3 episodes x 6 steps per mode, in the order real, zero, shuffled, fresh.
    shown = np.array(current).reshape(4, 3, 6, 16)
    seen = dict(zip(("real", "zero", "shuffled", "fresh"), shown))
    assert np.all(seen["zero"] == 0.0)
    # Episode i is shown episode i + 1's latents (mod 3), frame for frame.
    for i in range(3):
        assert np.array_equal(seen["shuffled"][i], seen["real"][(i + 1) % 3])
    assert not np.array_equal(seen["real"][0], seen["real"][1])  # the scenes differ, so do their latents
    assert not np.allclose(seen["fresh"], seen["real"])
    with pytest.raises(ValueError, match="latent modes"):
        evaluate_with_latents(make_env, act, 1, ("blurred",))
