"""PPO training of one (task, action space, seed) with Stable-Baselines3.

Network: a 4-layer feed-forward network (thesis section 6.4) for the policy
and, separately, for the value function: three hidden layers of
``HIDDEN_UNITS`` tanh units and the linear output layer. Small on purpose:
on the shared 2-core machine every PPO epoch competes with the simulator.

Hyperparameters (:data:`PPO_HYPERPARAMETERS`) are SB3 PPO arguments. The
thesis lists none for PPO (its Table B.1 is the TD3 table of chapter 7, of
which the 400-step episode is used for push). Rewards are normalised for the
critic (``VecNormalize(norm_obs=False)``); observations are scaled by the
observation spec itself, so nothing but the network travels with a policy.

Outputs under ``out_dir``: ``model.zip`` (the final policy), ``checkpoints/``,
``progress.csv`` and TensorBoard events (SB3 logger), ``episodes.csv`` (every
training episode: timesteps, return, length, success, final distance),
``train.json`` (what ran, with which settings, how long; written at the start
with ``"status": "running"`` and completed at the end, so that a checkpoint of
a run still in progress can be evaluated and shipped: :func:`policy_node.train_record.checkpoint_record`).
"""
from __future__ import annotations

import csv
import json
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from policy_node.timing import DEFAULT_CONTROL_HZ
from policy_node.train_record import training_metadata

if TYPE_CHECKING:
    from stable_baselines3.common.vec_env import VecEnv, VecMonitor

HIDDEN_UNITS = 64
N_ENVS = 4
PPO_HYPERPARAMETERS = {
    "learning_rate": 5e-4,
    "n_steps": 256,  # per env: 1024 transitions per update with N_ENVS
    "batch_size": 128,
    "n_epochs": 10,
    "gamma": 0.98,
    "gae_lambda": 0.95,
    "clip_range": 0.2,
    "ent_coef": 0.0,
    "vf_coef": 0.5,
    "max_grad_norm": 0.5,
    "target_kl": None,  # SB3's default: no early stop of the epochs on the policy's KL
}
POLICY_KWARGS = {"net_arch": {"pi": [HIDDEN_UNITS] * 3, "vf": [HIDDEN_UNITS] * 3},
                 "log_std_init": -1.0}


@dataclass
class TrainConfig:
    task: str = "reach"
    action_space: str = "JV"
    seed: int = 0
    total_steps: int = 100_000
    control_hz: int = DEFAULT_CONTROL_HZ
    profile: str = "nominal"
    n_envs: int = N_ENVS
    checkpoint_every: int = 50_000
    threads: int = 1
    box_orientation: bool = False
    resume: bool = False  # continue the run's model.zip for total_steps more steps
    init: str = ""  # a trained model (a run's model.zip or checkpoint) whose network this run starts from
    ppo: dict = field(default_factory=dict)  # overrides of PPO_HYPERPARAMETERS
    env_kwargs: dict = field(default_factory=dict)
    robot_model: str = "panda"
    # PPO's initial log std of the Gaussian policy (POLICY_KWARGS' -1.0 unless set): its exploration
    # in action units, i.e. ~0.37 of a space's half range per policy step.
    log_std_init: float = POLICY_KWARGS["log_std_init"]

    def policy_kwargs(self) -> dict:
        return {**POLICY_KWARGS, "log_std_init": float(self.log_std_init)}

    def env_settings(self) -> dict:
        settings = dict(task=self.task, action_space=self.action_space, control_hz=self.control_hz,
                        profile=self.profile, box_orientation=self.box_orientation, **self.env_kwargs)
        if self.robot_model != "panda":  # a Panda run's settings stay what they always were
            settings["robot_model"] = self.robot_model
        return settings


def _callbacks(out_dir: Path, config: TrainConfig):
    from stable_baselines3.common.callbacks import BaseCallback, CheckpointCallback
    from tqdm import tqdm

    class EpisodeLog(BaseCallback):
        """One CSV row per finished training episode, and a tqdm bar over the step budget."""

        def _on_training_start(self) -> None:
            appending = config.resume and (out_dir / "episodes.csv").is_file()
            self._file = open(out_dir / "episodes.csv", "a" if appending else "w", newline="")
            self._csv = csv.writer(self._file)
            if not appending:
                self._csv.writerow(["timesteps", "return", "length", "success", "final_distance", "ecv", "nte"])
            self._bar = tqdm(total=config.total_steps, unit="step", dynamic_ncols=True,
                             desc=f"{config.task}/{config.action_space}/s{config.seed}", file=sys.stderr,
                             mininterval=5.0)
            self._recent: list[float] = []

        def _on_step(self) -> bool:
            self._bar.update(self.training_env.num_envs)
            for info in self.locals["infos"]:
                if "episode" in info:
                    ep = info["episode"]
                    self._csv.writerow([self.num_timesteps, f"{ep['r']:.4f}", ep["l"],
                                        int(bool(info.get("is_success", False))),
                                        f"{info.get('distance', float('nan')):.5f}",
                                        f"{info.get('ecv', float('nan')):.4f}", f"{info.get('nte', float('nan')):.5f}"])
                    self._recent = (self._recent + [float(ep["r"])])[-20:]
                    self._bar.set_postfix(ret=f"{np.mean(self._recent):.1f}")
                    self._file.flush()
            return True

        def _on_training_end(self) -> None:
            self._file.close()
            self._bar.close()

    checkpoints = CheckpointCallback(save_freq=max(config.checkpoint_every // config.n_envs, 1),
                                     save_path=str(out_dir / "checkpoints"), name_prefix="ppo")
    return [EpisodeLog(), checkpoints]


def make_vec_env(config: TrainConfig, seed: int) -> VecMonitor:
    from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor

    from policy_node.envs import PandaEnv

    settings = config.env_settings()
    env_fns = [lambda i=i: PandaEnv(seed=seed * 1000 + i, **settings) for i in range(config.n_envs)]
    return VecMonitor(DummyVecEnv(env_fns), info_keywords=("is_success", "distance", "ecv", "nte"))


def train(config: TrainConfig, out_dir: Path, command: str = "") -> Path:
    """Train one policy; returns the path of ``model.zip``."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.logger import configure
    from stable_baselines3.common.vec_env import VecNormalize

    torch.set_num_threads(config.threads)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    env = VecNormalize(make_vec_env(config, config.seed), norm_obs=False, norm_reward=True,
                       gamma={**PPO_HYPERPARAMETERS, **config.ppo}["gamma"])
    previous = json.loads((out_dir / "train.json").read_text()) if config.resume else None
    if previous is not None:
        # The reward normalisation statistics restart; the network and optimiser continue.
        model = PPO.load(out_dir / "model.zip", env=env, device="cpu")
    elif config.init:
        # The network and optimiser of another run, this run's hyperparameters (the extra
        # arguments of load replace the saved ones before SB3 rebuilds its schedules and buffer).
        model = PPO.load(config.init, env=env, device="cpu", seed=config.seed,
                         **{**PPO_HYPERPARAMETERS, **config.ppo})
    else:
        model = PPO("MlpPolicy", env, seed=config.seed, verbose=0, device="cpu",
                    policy_kwargs=config.policy_kwargs(), **{**PPO_HYPERPARAMETERS, **config.ppo})
    model.set_logger(configure(str(out_dir), ["csv", "tensorboard"]))
    origin = _origin(config.init) if config.init else None
    if previous is None:
        running = training_record(config, env, 0, 0.0, command)
        if origin is not None:
            running["initialised_from"] = origin
        (out_dir / "train.json").write_text(json.dumps({**running, "status": "running"}, indent=2) + "\n")
    start = time.time()
    model.learn(total_timesteps=config.total_steps, callback=_callbacks(out_dir, config),
                reset_num_timesteps=previous is None)
    wall = time.time() - start
    path = out_dir / "model.zip"
    model.save(path)
    record = training_record(config, env, int(model.num_timesteps), wall, command)
    if origin is not None:
        record["initialised_from"] = origin
    if previous is not None:
        record["command"] = f"{previous['command']} && {command}"
        record["wall_time_s"] = round(previous["wall_time_s"] + wall, 1)
    (out_dir / "train.json").write_text(json.dumps(record, indent=2) + "\n")
    env.close()
    return path


def _origin(init: str) -> dict:
    """Where a run that starts from another run's model came from (``train.json["initialised_from"]``)."""
    parent = training_metadata(Path(init))
    return {"model": str(init), "steps": parent["steps"], "command": parent["command"], "ppo": parent.get("ppo")}


def training_record(config: TrainConfig, env: VecEnv, steps: int, wall: float, command: str) -> dict:
    """``train.json``: what ran, with which settings; what the policy needs to be deployed."""
    spec = env.get_attr("obs_spec")[0]
    controller = env.get_attr("controller")[0]
    return {
        "task": config.task, "action_space": config.action_space, "seed": config.seed,
        "steps": int(steps), "control_hz": config.control_hz, "profile": config.profile,
        "observation_spec": spec.describe(), "ppo": {**PPO_HYPERPARAMETERS, **config.ppo},
        "policy_kwargs": config.policy_kwargs(),
        # What the controller must run for this policy (the graph and the evaluation apply it).
        "controller_config": {"velocity_scale": float(controller.config.velocity_scale)},
        "robot_rate_limit": bool(env.get_attr("robot_rate_limit")[0]),
        "safety_layer": bool(config.env_kwargs.get("safety", False)),
        "reward_weights": env.get_attr("weights")[0].as_dict(),
        "n_envs": config.n_envs, "wall_time_s": round(wall, 1),
        "steps_per_s": round(steps / wall, 1) if wall > 0 else None, "command": command,
    }


def read_episodes(out_dir: Path) -> tuple[np.ndarray, np.ndarray]:
    """(timesteps, return) of every training episode of a run."""
    steps, returns = [], []
    with open(Path(out_dir) / "episodes.csv") as f:
        for row in csv.DictReader(f):
            steps.append(int(row["timesteps"]))
            returns.append(float(row["return"]))
    return np.array(steps), np.array(returns)
