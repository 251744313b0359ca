"""The lifting task through the deployment's controllers (clas.deployed_env): a gymnasium environment that is
the graph's ROS-free composition step for step, and a CLAS run trained and resumed on it."""
from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env

from clas.agent import ClasAgent
from clas.config import scene_config
from clas.decentralised import DEFAULT_POLICY_DIR, loop_settings, run_graph_episode
from clas.deployed_env import DeployedLiftEnv
from clas.envs import MultiPandaLiftEnv
from clas.train import CHECKPOINT, Trainer, config_from_dict, main

pytestmark = pytest.mark.unit


def test_the_environment_passes_gymnasiums_checks_and_matches_the_velocity_actuator_one():
    env = DeployedLiftEnv(max_episode_steps=5)
    check_env(env, skip_render_check=True)
    reference = MultiPandaLiftEnv()
    assert env.observation_space == reference.observation_space and env.action_space == reference.action_space
    obs, info = env.reset(seed=3)
    ref_obs, _ = reference.reset(seed=3)
    # The bridge's reset of a seed is the environment's (sim_bridge.lift_sim): o_i's TCP pose from the agents'
    # Pinocchio kinematics agrees with MuJoCo's to float32 noise.
    for key in obs:
        np.testing.assert_allclose(obs[key], ref_obs[key], atol=1e-5)
    assert not info["unstable"] and not info["is_success"]


def test_each_step_is_the_graphs_composition_with_the_agents_observations(one_torch_thread):
    """The shipped CLAS agents on the environment give the ROS-free graph episode's pot heights and return
    exactly: the observation is what the agents compute from the topics."""
    agents = [ClasAgent(DEFAULT_POLICY_DIR, i) for i in range(2)]
    steps, seed = 30, 10001
    graph = run_graph_episode(agents, seed, loop_settings(), steps)
    env = DeployedLiftEnv(max_episode_steps=steps)
    obs, _ = env.reset(seed=seed)
    heights, total, truncated = [], 0.0, False
    while not truncated:
        action = np.concatenate([a.act(obs[f"arm_{a.agent}"], obs["pot"]) for a in agents])
        obs, reward, terminated, truncated, info = env.step(action)
        assert not terminated
        heights.append(info["pot_height"])
        total += reward
    assert heights == graph["pot_height"] and total == pytest.approx(graph["return"], abs=1e-12)


def test_bad_actions_are_refused_and_the_disturbance_is_not_offered():
    env = DeployedLiftEnv(max_episode_steps=5)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(7))
    with pytest.raises(ValueError, match="non-finite"):
        env.step(np.full(14, np.nan))
    with pytest.raises(ValueError, match="disturbance"):
        env.set_disturbance((200.0, 250.0))
    env.set_disturbance(None)


def test_a_run_on_the_controllers_trains_checkpoints_and_resumes(tmp_path, one_torch_thread):
    torch.set_flush_denormal(True)
    run = tmp_path / "run"
    args = ["--scene", "dual-arm-lift", "--preset", "smoke", "--steps", "20", "--warmup", "10", "--episode-steps",
            "10", "--control", "controller", "--run-dir", str(run), "--no-progress"]
    assert main(args) == 0
    config = json.loads((run / "config.json").read_text())
    assert config["control"] == "controller"
    trainer = Trainer(dataclasses.replace(config_from_dict(config), total_steps=30), run, tensorboard=False,
                      progress=False)
    assert trainer.steps == 20 and isinstance(trainer.env, DeployedLiftEnv)
    assert isinstance(trainer.eval_env, DeployedLiftEnv)
    trainer.train()
    assert trainer.steps == 30 and (run / CHECKPOINT).is_file()
    with pytest.raises(ValueError, match="1 ms physics"):
        scene_config("dual-arm-lift", control="controller", physics_dt=0.002)
    with pytest.raises(ValueError, match="control must be one of"):
        scene_config("dual-arm-lift", control="torque")


def test_the_study_trains_each_of_its_runs_on_the_control_it_was_given():
    import argparse

    from clas.study import specs
    args = argparse.Namespace(seeds=[0, 1], methods=["clas", "single"], scene="dual-arm-lift", preset="smoke",
                              warmup=None, episode_steps=None, physics_dt=None, control="controller", episodes=2,
                              disturbance=None, steps=100, cpus_per_run=1, gpus_per_run=0)
    runs = specs(args)
    assert len(runs) == 4
    for run in runs:
        i = run.train.index("--control")
        assert run.train[i + 1] == "controller"
    assert all("--control" not in run.train for run in specs(argparse.Namespace(**{**vars(args), "control": None})))
