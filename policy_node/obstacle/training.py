"""TD3 training of the obstacle-avoidance policy: RPL (residual over the RMP baseline) or VL.

Algorithm: Stable-Baselines3 TD3 with prioritized replay (:mod:`policy_node.obstacle.per_td3`).
Networks: MLPs with two hidden layers, actor 100-100 (Table B.2.2.2), critic 256-256 (the
thesis's 500-500 costs ~4x the update time on this shared CPU), ReLU hidden units in both
(SB3 shares one activation; the thesis's actor uses tanh), tanh actor output.
Table B.1: policy noise 0.2, exploration noise 0.5 -> 0.3 (Gaussian, linear over the run),
memory 300000, batch 64, learning rate 1e-3; max episode steps: see the env (300 here).
Other TD3 settings are SB3's defaults (gamma 0.99, tau 0.005, policy delay 2, noise clip 0.5),
one gradient step per environment step after 1000 warm-up steps.

Outputs under ``out_dir``: ``model.zip``, ``episodes.csv`` (every training episode: env steps,
return, length, success, collision, final distance, the four reward terms), ``train.json``
(settings, encoder, wall time), SB3's ``progress.csv``.
"""
from __future__ import annotations

import csv
import json
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

TD3_HYPERPARAMETERS = {
    "learning_rate": 1e-3,
    "buffer_size": 300_000,
    "batch_size": 64,
    "learning_starts": 1000,
    "train_freq": 1,
    "gradient_steps": 1,
    "gamma": 0.99,
    "tau": 0.005,
    "policy_delay": 2,
    "target_policy_noise": 0.2,
    "target_noise_clip": 0.5,
}
POLICY_KWARGS = {"net_arch": {"pi": [100, 100], "qf": [256, 256]}}
EXPLORATION_NOISE = (0.5, 0.3)  # sigma at the start and at the end of training
PER = {"alpha": 0.6, "beta0": 0.4}
MODES = {"RPL": True, "VL": False}  # mode -> the RMP goal attractor (baseline) on
TERMS = ("collide", "goal", "dist", "control")


@dataclass
class ObstacleTrainConfig:
    mode: str = "RPL"
    seed: int = 0
    total_steps: int = 20_000
    n_obstacles: int = 1
    encoder_weights: str | None = None  # None: the shipped weights if present, else fresh
    threads: int = 1
    learning_starts: int = TD3_HYPERPARAMETERS["learning_starts"]

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ValueError(f"mode must be RPL or VL, got {self.mode!r}")
        if self.total_steps < 1:
            raise ValueError("total_steps must be positive")


def make_env(config: ObstacleTrainConfig, seed: int):
    from policy_node.obstacle.env import PandaObstacleEnv
    return PandaObstacleEnv(n_obstacles=config.n_obstacles, baseline=MODES[config.mode], seed=seed,
                            encoder_weights=config.encoder_weights)


def _callbacks(out_dir: Path, config: ObstacleTrainConfig, noise):
    from stable_baselines3.common.callbacks import BaseCallback
    from tqdm import tqdm

    class EpisodeLog(BaseCallback):
        """A CSV row per training episode, the exploration-noise schedule and a tqdm bar."""

        def _on_training_start(self) -> None:
            self._file = open(out_dir / "episodes.csv", "w", newline="")
            self._csv = csv.writer(self._file)
            self._csv.writerow(["timesteps", "return", "length", "success", "collision", "final_distance",
                                *(f"r_{t}" for t in TERMS)])
            self._bar = tqdm(total=config.total_steps, unit="step", desc=f"obstacle/{config.mode}/s{config.seed}",
                             file=sys.stderr, mininterval=10.0, dynamic_ncols=True)
            self._ret, self._len, self._terms = 0.0, 0, dict.fromkeys(TERMS, 0.0)
            self._recent: list[int] = []

        def _on_step(self) -> bool:
            frac = min(1.0, self.num_timesteps / config.total_steps)
            noise._sigma[:] = EXPLORATION_NOISE[0] + (EXPLORATION_NOISE[1] - EXPLORATION_NOISE[0]) * frac
            self._bar.update(1)
            info, reward = self.locals["infos"][0], float(self.locals["rewards"][0])
            self._ret += reward
            self._len += 1
            for t in TERMS:
                self._terms[t] += info["terms"][t]
            if self.locals["dones"][0]:
                success = int(bool(info.get("is_success", False)))
                self._csv.writerow([self.num_timesteps, f"{self._ret:.4f}", self._len, success,
                                    int(bool(info.get("collision", False))), f"{info['distance']:.5f}",
                                    *(f"{self._terms[t]:.4f}" for t in TERMS)])
                self._file.flush()
                self._recent = (self._recent + [success])[-20:]
                self._bar.set_postfix(ret=f"{self._ret:.1f}", succ20=f"{np.mean(self._recent):.2f}")
                self._ret, self._len, self._terms = 0.0, 0, dict.fromkeys(TERMS, 0.0)
            return True

        def _on_training_end(self) -> None:
            self._file.close()
            self._bar.close()

    return EpisodeLog()


def train(config: ObstacleTrainConfig, out_dir: Path, command: str = "") -> Path:
    """Train one policy; returns the path of ``model.zip``."""
    import torch
    from stable_baselines3.common.logger import configure
    from stable_baselines3.common.noise import NormalActionNoise

    from policy_node.obstacle.per_td3 import PERTD3, PrioritizedReplayBuffer

    torch.set_num_threads(config.threads)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    env = make_env(config, config.seed)
    noise = NormalActionNoise(np.zeros(7), np.full(7, EXPLORATION_NOISE[0]))
    model = PERTD3("MlpPolicy", env, seed=config.seed, verbose=0, device="cpu", action_noise=noise,
                   policy_kwargs=POLICY_KWARGS, replay_buffer_class=PrioritizedReplayBuffer,
                   replay_buffer_kwargs={"alpha": PER["alpha"], "beta0": PER["beta0"]},
                   beta0=PER["beta0"], beta_steps=config.total_steps,
                   **dict(TD3_HYPERPARAMETERS, learning_starts=config.learning_starts))
    model.set_logger(configure(str(out_dir), ["csv"]))
    start = time.time()
    model.learn(total_timesteps=config.total_steps, callback=_callbacks(out_dir, config, noise))
    wall = time.time() - start
    path = out_dir / "model.zip"
    model.save(path, exclude=["replay_buffer"])
    record = {
        "config": asdict(config), "baseline": MODES[config.mode], "steps": int(model.num_timesteps),
        "env": {"id": "PandaObstacle-v0", "observation_dim": env.obs_dim, "latent_dim": env.latent_dim,
                "policy_hz": env.policy_hz, "control_hz": env.control_hz, "max_episode_steps": env.max_episode_steps,
                "hold_steps": env.hold_steps, "goal_radius": env.goal_radius},
        "encoder": env.encoder_info, "td3": TD3_HYPERPARAMETERS, "policy_kwargs": POLICY_KWARGS,
        "exploration_noise": EXPLORATION_NOISE, "prioritized_replay": PER,
        "wall_time_s": round(wall, 1), "steps_per_s": round(model.num_timesteps / wall, 2), "command": command,
    }
    (out_dir / "train.json").write_text(json.dumps(record, indent=2) + "\n")
    env.close()
    return path


def read_episodes(out_dir: Path) -> dict[str, np.ndarray]:
    with open(Path(out_dir) / "episodes.csv") as f:
        rows = list(csv.DictReader(f))
    return {k: np.array([float(r[k]) for r in rows]) for k in (rows[0].keys() if rows else ())}
