"""Resuming the off-policy learner (TD3, chapter 7): a checkpoint carries the replay buffer, so the
resumed model makes the same next update as the one that kept going; a killed run resumes from it."""
from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from policy_node.obstacle.training import (ObstacleTrainConfig, build_model, last_checkpoint, load_checkpoint,
                                           make_env, save_checkpoint, train)

pytestmark = pytest.mark.unit

CONFIG = dict(mode="RPL", learning_starts=50, encoder_weights="fresh", eval_every=0, actor_starts=0)


def _quiet(model):
    """A logger that writes nothing (SB3's default makes a /tmp/SB3-<time> folder per learn())."""
    from stable_baselines3.common.logger import Logger
    model.set_logger(Logger(folder=None, output_formats=[]))
    return model


def _update(model) -> list[np.ndarray]:
    _quiet(model)
    np.random.seed(7)
    torch.manual_seed(7)
    model.train(gradient_steps=1, batch_size=32)
    return [p.detach().numpy().copy() for p in [*model.critic.parameters(), *model.actor.parameters()]]


def test_a_resumed_td3_model_makes_the_same_next_update(tmp_path):
    config = ObstacleTrainConfig(total_steps=120, **CONFIG)
    env = make_env(config, 0)
    model, _ = build_model(config, env)
    _quiet(model).learn(total_timesteps=120)
    save_checkpoint(model, tmp_path, {"best": None, "recent": []})
    assert last_checkpoint(tmp_path) == 120
    resumed, state = load_checkpoint(tmp_path, make_env(config, 0))
    assert state["steps"] == 120 and resumed.replay_buffer.pos == model.replay_buffer.pos == 120
    np.testing.assert_array_equal(resumed.replay_buffer.priorities, model.replay_buffer.priorities)
    before = [p.detach().numpy().copy() for p in [*resumed.critic.parameters(), *resumed.actor.parameters()]]
    after, expected = _update(resumed), _update(model)
    assert any(not np.array_equal(a, b) for a, b in zip(after, before))  # the update changed the networks
    for a, b in zip(after, expected):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(resumed.replay_buffer.priorities, model.replay_buffer.priorities)


def test_a_killed_td3_run_resumes_from_its_last_checkpoint(tmp_path):
    # Checkpoints at the episode ends after every step (checkpoint_every=1): the last of the
    # 400-step run is at its last episode end, before 400.
    train(ObstacleTrainConfig(total_steps=400, checkpoint_every=1, **CONFIG), tmp_path, command="first")
    steps = last_checkpoint(tmp_path)
    assert steps is not None and 0 < steps < 400
    assert sorted(p.name for p in (tmp_path / "checkpoints").iterdir()) == sorted(
        [f"td3_{steps}_steps.zip", f"td3_replay_buffer_{steps}.pkl", f"td3_state_{steps}.json"])
    (tmp_path / "model.zip").unlink()  # as if killed after that checkpoint
    (tmp_path / "train.json").unlink()
    train(ObstacleTrainConfig(total_steps=400, checkpoint_every=0, resume=True, **CONFIG), tmp_path, command="again")
    record = json.loads((tmp_path / "train.json").read_text())
    assert record["steps"] == 400 and record["resumed_from"] == steps
    rows = [int(r.split(",")[0]) for r in (tmp_path / "episodes.csv").read_text().splitlines()[1:]]
    assert rows == sorted(rows) and rows[0] <= steps  # the episodes before the checkpoint are kept, once


def test_a_run_is_not_resumed_with_other_settings_than_its_checkpoints(tmp_path):
    train(ObstacleTrainConfig(total_steps=200, checkpoint_every=1, **CONFIG), tmp_path)
    steps = last_checkpoint(tmp_path)
    state = json.loads((tmp_path / "checkpoints" / f"td3_state_{steps}.json").read_text())
    assert state["config"]["obstacle_shapes"] == ["cuboid", "sphere", "cylinder"]
    (tmp_path / "model.zip").unlink()
    with pytest.raises(ValueError, match=r"obstacle_shapes .* -> \['sphere'\]"):
        train(ObstacleTrainConfig(total_steps=300, resume=True, obstacle_shapes=("sphere",), **CONFIG), tmp_path)
    assert last_checkpoint(tmp_path) == steps  # nothing lost
    # A longer budget is what resuming is for.
    train(ObstacleTrainConfig(total_steps=300, resume=True, checkpoint_every=0, **CONFIG), tmp_path)
    assert json.loads((tmp_path / "train.json").read_text())["resumed_from"] == steps
