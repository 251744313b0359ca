"""Prioritized replay (sampling by priority, importance weights, priority updates) and a short
real TD3 run of the obstacle training command with its outputs, and shipping a run."""
import json
from pathlib import Path

import numpy as np
import pytest
from gymnasium import spaces

from policy_node.obstacle.per_td3 import PrioritizedReplayBuffer

pytestmark = pytest.mark.unit

SHIPPED_ENCODER = Path(__file__).resolve().parents[1] / "policy_node" / "obstacle" / "policies" / "RPL" / "vae_encoder.pt"


def _buffer(n=4):
    buf = PrioritizedReplayBuffer(100, spaces.Box(-1, 1, (2,)), spaces.Box(-1, 1, (1,)), device="cpu",
                                  alpha=1.0, beta0=1.0)
    for i in range(n):
        buf.add(np.full((1, 2), i, np.float32), np.zeros((1, 2), np.float32), np.zeros((1, 1), np.float32),
                np.zeros(1), np.zeros(1), [{}])
    return buf


def test_prioritized_replay_samples_in_proportion_to_priority():
    buf = _buffer()
    assert np.allclose(buf.priorities[:4], 1.0)  # new transitions: the largest priority so far
    buf.update_priorities(np.arange(4), np.array([1.0, 0.0, 0.0, 3.0]) - buf.eps)
    np.random.seed(0)
    counts = np.zeros(4)
    for _ in range(200):
        buf.sample(50)
        counts += np.bincount(buf.last_indices, minlength=4)
    p = counts / counts.sum()
    expected = np.array([1.0, buf.eps, buf.eps, 3.0]) / (4 + 2 * buf.eps)
    assert np.allclose(p, expected, atol=0.02)
    # Importance weights (N P(i))^-beta / max: the rarest sample weighs 1, the most frequent least.
    buf.sample(64)
    w = buf.last_weights.numpy().ravel()
    idx = buf.last_indices
    assert w.max() == pytest.approx(1.0)
    if (idx == 3).any() and (idx == 0).any():
        assert w[idx == 3][0] == pytest.approx(w[idx == 0][0] / 3, rel=1e-5)
    assert buf.max_priority == pytest.approx(3.0)


def _episode_buffer(n_steps, rewards, dones, timeouts=None):
    buf = PrioritizedReplayBuffer(100, spaces.Box(-100, 100, (1,)), spaces.Box(-1, 1, (1,)), device="cpu",
                                  n_steps=n_steps, gamma=0.5)
    timeouts = timeouts or [False] * len(rewards)
    for i, (r, d, t) in enumerate(zip(rewards, dones, timeouts)):
        buf.add(np.full((1, 1), i, np.float32), np.full((1, 1), i + 1, np.float32), np.zeros((1, 1), np.float32),
                np.array([r]), np.array([d]), [{"TimeLimit.truncated": t}])
    return buf


def test_n_step_transitions_sum_discounted_rewards_and_stop_at_the_episode_end():
    # Episode 1: rewards 1, 2, 4 then a termination; episode 2: 8, 16 (ends in a time-out), then 32.
    rewards, dones = [1, 2, 4, 8, 16, 32], [False, False, True, False, True, False]
    timeouts = [False, False, False, False, True, False]
    buf = _episode_buffer(3, rewards, dones, timeouts)
    data = buf._get_samples(np.array([0, 1, 2, 3, 4]))
    # gamma 0.5: 1 + 2/2 + 4/4; 2 + 4/2 (terminal); 4 (terminal); 8 + 16/2 (time-out); 16 (time-out).
    assert data.rewards.numpy().ravel() == pytest.approx([3.0, 4.0, 4.0, 16.0, 16.0])
    assert data.discounts.numpy().ravel() == pytest.approx([0.125, 0.25, 0.5, 0.25, 0.5])
    # The target bootstraps from the last state reached, not after a termination, but after a time-out.
    assert data.next_observations.numpy().ravel() == pytest.approx([3, 3, 3, 5, 5])
    assert data.dones.numpy().ravel() == pytest.approx([1, 1, 1, 0, 0])
    one_step = _episode_buffer(1, rewards, dones, timeouts)._get_samples(np.array([0, 2, 4]))
    assert one_step.rewards.numpy().ravel() == pytest.approx([1, 4, 16])
    assert one_step.discounts.numpy().ravel() == pytest.approx([0.5, 0.5, 0.5])
    with pytest.raises(ValueError):
        _episode_buffer(0, rewards, dones)


def test_the_critic_target_discounts_by_the_transitions_own_discount():
    import torch as th
    from stable_baselines3.common.type_aliases import ReplayBufferSamples

    from policy_node.obstacle.per_td3 import PERTD3
    from policy_node.obstacle.training import ObstacleTrainConfig, make_env
    env = make_env(ObstacleTrainConfig(mode="VL", total_steps=10, encoder_weights="fresh"), 0)
    model = PERTD3("MlpPolicy", env, seed=0, device="cpu", target_policy_noise=0.0)
    obs = th.zeros((3, env.obs_dim))
    with th.no_grad():
        next_q = th.min(*model.critic_target(obs, model.actor_target(obs)))
    data = ReplayBufferSamples(obs, th.zeros((3, 7)), obs, th.tensor([[0.0], [0.0], [1.0]]),
                               th.tensor([[1.0], [2.0], [3.0]]), th.tensor([[0.25], [0.5], [0.5]]))
    target = model.critic_target_values(data)
    assert target.numpy().ravel() == pytest.approx([1 + 0.25 * next_q[0, 0].item(), 2 + 0.5 * next_q[1, 0].item(), 3.0],
                                                   rel=1e-5)
    one_step = ReplayBufferSamples(*data[:5])  # no discounts: gamma
    assert model.critic_target_values(one_step).numpy()[0, 0] == pytest.approx(1 + model.gamma * next_q[0, 0].item(),
                                                                               rel=1e-5)
    env.close()


def test_the_actor_starts_at_zero_action(tmp_path):
    """The policy outputs a = 0 for any observation until the actor starts learning (critic
    burn-in): RPL starts as the baseline. Here the critic learns from step 100, the actor not."""
    from policy_node.obstacle.store import load_policy
    from policy_node.obstacle.training import ObstacleTrainConfig, train
    path = train(ObstacleTrainConfig(mode="RPL", total_steps=150, learning_starts=100, encoder_weights="fresh",
                                     eval_every=0, actor_starts=10_000), tmp_path)
    model = load_policy(path)
    obs = np.random.default_rng(0).normal(size=(5, model.observation_space.shape[0])).astype(np.float32)
    assert np.array_equal(model.predict(obs, deterministic=True)[0], np.zeros((5, 7)))


def test_bad_training_settings_are_rejected():
    from policy_node.obstacle.training import ObstacleTrainConfig
    for bad in ({"exploration_noise": (0.5,)}, {"exploration_noise": (-0.1, 0.1)}, {"eval_every": -1},
                {"eval_episodes": 0}, {"actor_starts": -1}, {"mode": "XL"}, {"total_steps": 0}, {"n_steps": 0},
                {"held_release": -0.5}, {"obstacle_layout": "sideways"}):
        with pytest.raises(ValueError):
            ObstacleTrainConfig(**bad)


def test_short_td3_run_writes_model_episodes_and_manifest(tmp_path):
    from policy_node.obstacle.training import ObstacleTrainConfig, train
    config = ObstacleTrainConfig(mode="VL", total_steps=150, learning_starts=100, encoder_weights="fresh",
                                 eval_every=75, eval_episodes=1, actor_starts=0)
    path = train(config, tmp_path)
    assert path.is_file()
    record = json.loads((tmp_path / "train.json").read_text())
    assert record["steps"] == 150 and record["baseline"] is False
    assert record["encoder"]["weights"].startswith("fresh")
    assert record["exploration_noise"] == [0.2, 0.1] and record["controller"]["rmp_action_scale"] == 0.5
    assert record["exploration"].startswith("HeldRandomActionNoise(") and "start_prob=0.5" in record["exploration"]
    # Deterministic validation at 75 and 150 steps; the better one is kept as best_model.zip.
    rows = (tmp_path / "evaluations.csv").read_text().splitlines()
    assert rows[0].startswith("timesteps,success_rate") and [r.split(",")[0] for r in rows[1:]] == ["75", "150"]
    assert (tmp_path / "best_model.zip").is_file() and record["best_validation"]["timesteps"] in (75, 150)
    lines = (tmp_path / "episodes.csv").read_text().splitlines()
    assert lines[0].startswith("timesteps,return,length,success,collision")
    from policy_node.obstacle.store import load_policy
    model = load_policy(path)
    assert model.actor.mu[0].out_features == 100  # two hidden layers of 100
    assert np.any(model.actor.mu[-2].weight.detach().numpy() != 0)  # the actor learned (actor_starts=0)
    # The report: curves (training and validation) and the table.
    from policy_node.obstacle.report import write_report
    png, bands, terms, table, summary = write_report([tmp_path], tmp_path / "report")
    assert png.stat().st_size > 0 and bands.name == "training_bands.png" and terms.name == "reward_terms.png"
    assert f"| {tmp_path.name} | VL | 150 |" in table.read_text()
    assert json.loads(summary.read_text())["training"][0]["steps"] == 150
    # The actor learns at a tenth of the critic's rate.
    assert model.actor.optimizer.param_groups[0]["lr"] == pytest.approx(1e-4)
    assert model.critic.optimizer.param_groups[0]["lr"] == pytest.approx(1e-3)


def test_ship_copies_the_policy_its_encoder_and_its_evaluation(tmp_path):
    import hashlib

    from policy_node.obstacle.evaluation import evaluate_run
    from policy_node.obstacle.store import ship
    from policy_node.obstacle.training import ObstacleTrainConfig, train

    run = tmp_path / "VL_run"
    train(ObstacleTrainConfig(mode="VL", total_steps=150, learning_starts=100, encoder_weights="fresh", eval_every=0), run)
    with pytest.raises(ValueError, match="no evaluation of run VL_run"):
        ship(run, [], root=tmp_path / "policies")
    record = json.loads((run / "train.json").read_text())
    with pytest.raises(ValueError, match="encoder .* missing or changed"):
        ship(run, [{"name": "VL_run", "episodes": []}], root=tmp_path / "policies")
    # As if trained with a real encoder file: the shipped RPL's copy.
    encoder = SHIPPED_ENCODER
    record["encoder"] = {"weights": str(encoder), "sha256": hashlib.sha256(encoder.read_bytes()).hexdigest()}
    (run / "train.json").write_text(json.dumps(record))
    evaluation = evaluate_run(run, n_episodes=1)[0]
    shipped = ship(run, [evaluation], root=tmp_path / "policies")
    manifest = json.loads(shipped.with_name("manifest.json").read_text())
    assert shipped.parent.name == "VL" and manifest["mode"] == "VL" and manifest["action_space"] == "RMP"
    assert manifest["policy_sha256"] == hashlib.sha256(shipped.read_bytes()).hexdigest()
    assert shipped.with_name("vae_encoder.pt").read_bytes() == encoder.read_bytes()
    assert manifest["evaluation_episodes"] == evaluation["episodes"] and manifest["checkpoint"] == "model.zip"
    from policy_node.obstacle.runtime import deployment_requirements
    controller = deployment_requirements(shipped)["controller"]
    assert controller["rmp_baseline"] is False
    assert controller["rmp_reactive_gain"] == record["controller"]["rmp_reactive_gain"] == 100.0


def test_held_random_actions_last_their_duration_and_restart_with_episodes():
    from policy_node.obstacle.exploration import HeldRandomActionNoise
    noise = HeldRandomActionNoise(7, sigma=0.0, start_prob=1.0, step_prob=0.0, steps=(5, 5), seed=0)
    first = [noise() for _ in range(8)]
    assert all(np.array_equal(first[0], a) for a in first[:5]) and np.all(np.abs(first[0]) <= 1)
    assert np.any(first[0] != 0) and all(np.array_equal(a, np.zeros(7)) for a in first[5:])
    noise.reset()  # a new episode starts with a new held action
    again = noise()
    assert np.any(again != 0) and not np.array_equal(again, first[0])
    # Gaussian part alone: zero-mean, sigma as set (the training callback anneals it).
    gaussian = HeldRandomActionNoise(7, sigma=0.2, start_prob=0.0, step_prob=0.0, seed=1)
    samples = np.array([gaussian() for _ in range(4000)])
    assert abs(samples.mean()) < 0.01 and samples.std() == pytest.approx(0.2, rel=0.05)
    # Mid-episode starts at step_prob per step.
    rare = HeldRandomActionNoise(7, sigma=0.0, start_prob=0.0, step_prob=0.05, steps=(1, 1), seed=2)
    starts = np.mean([np.any(rare() != 0) for _ in range(4000)])
    assert starts == pytest.approx(0.05, abs=0.015)
    with pytest.raises(ValueError):
        HeldRandomActionNoise(7, sigma=0.1, steps=(10, 5))


def test_held_random_actions_replace_the_actors_action_as_ez_greedy_or_add_to_it():
    from policy_node.obstacle.exploration import HeldRandomActionNoise
    saturated = np.ones(7, dtype=np.float32)  # an actor at +1 on every joint
    for replace in (True, False):
        noise = HeldRandomActionNoise(7, sigma=0.0, start_prob=1.0, step_prob=0.0, steps=(3, 3), seed=0,
                                      replace=replace)
        explored = [noise.explore(saturated) for _ in range(4)]
        held = noise.offset
        expected = held if replace else np.clip(1.0 + held, -1, 1)
        assert all(np.allclose(a, expected) for a in explored[:3]), replace
        assert np.allclose(explored[3], saturated)  # the held action is over: the actor's again
    assert "replace=True" in repr(HeldRandomActionNoise(7, 0.1, replace=True))


def test_held_random_actions_fade_out_over_their_release():
    from policy_node.obstacle.exploration import HeldRandomActionNoise
    noise = HeldRandomActionNoise(7, sigma=0.0, start_prob=1.0, step_prob=0.0, steps=(4, 4), seed=0, release=0.75)
    offsets = [noise() for _ in range(9)]
    held = noise.offset
    weights = [float(np.dot(a, held) / np.dot(held, held)) for a in offsets]
    assert weights == pytest.approx([1, 1, 1, 1, 0.75, 0.5, 0.25, 0, 0], abs=1e-6)
    # Replacing, a release blends the held action back into the actor's.
    blend = HeldRandomActionNoise(7, sigma=0.0, start_prob=1.0, step_prob=0.0, steps=(2, 2), seed=0,
                                  replace=True, release=1.0)
    actor = np.full(7, 0.5, dtype=np.float32)
    explored = [blend.explore(actor) for _ in range(5)]
    u = blend.offset
    assert np.allclose(explored[1], np.clip(u, -1, 1)) and np.allclose(explored[4], actor)
    assert np.allclose(explored[2], np.clip(2 / 3 * u + actor / 3, -1, 1), atol=1e-6)
    assert "release=1.0" in repr(blend)
    with pytest.raises(ValueError):
        HeldRandomActionNoise(7, sigma=0.1, release=-1)


def test_td3_explores_with_the_held_action_in_place_of_the_actors(tmp_path):
    """PERTD3 hands the actor's action to the noise's ``explore``: replaced while held."""
    from policy_node.obstacle.exploration import HeldRandomActionNoise
    from policy_node.obstacle.per_td3 import PERTD3
    from policy_node.obstacle.training import ObstacleTrainConfig, make_env, zero_output_layer
    env = make_env(ObstacleTrainConfig(mode="VL", total_steps=10), 0)
    noise = HeldRandomActionNoise(7, sigma=0.0, start_prob=1.0, step_prob=0.0, steps=(50, 50), seed=3, replace=True)
    model = PERTD3("MlpPolicy", env, action_noise=noise, learning_starts=0, seed=0, device="cpu")
    zero_output_layer(model)
    model._last_obs = np.zeros((1, env.obs_dim), dtype=np.float32)
    noise.reset()
    action, buffer_action = model._sample_action(0, noise, 1)
    assert np.allclose(action[0], noise.offset) and np.allclose(buffer_action[0], noise.offset)
    env.close()


def test_a_run_on_another_layout_is_named_by_it_and_evaluated_on_it(tmp_path):
    """obstacle_train --layout: the run's folder and train.json say the layout, and obstacle_eval
    evaluates the policy on the layout it was trained on unless told another."""
    import json

    from policy_node.obstacle.cli import eval_main, train_main
    assert train_main(["--mode", "VL", "--steps", "120", "--layout", "offset_large", "--encoder", "fresh",
                       "--eval-every", "0", "--checkpoint-every", "0", "--out", str(tmp_path)]) == 0
    run = tmp_path / "VL_o1_offset_large_s0"
    assert json.loads((run / "train.json").read_text())["config"]["obstacle_layout"] == "offset_large"
    out = tmp_path / "eval.json"
    assert eval_main([str(run), "--episodes", "1", "--latent", "zero", "--json", str(out)]) == 0
    assert eval_main([str(run), "--episodes", "1", "--latent", "zero", "--layout", "centred",
                      "--json", str(tmp_path / "centred.json")]) == 0
    assert json.loads(out.read_text())[0]["obstacle_layout"] == "offset_large"
    assert json.loads((tmp_path / "centred.json").read_text())[0]["obstacle_layout"] == "centred"
