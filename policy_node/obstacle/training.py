"""TD3 training of the obstacle-avoidance policy: RPL (residual over the RMP baseline) or VL.

Algorithm: Stable-Baselines3 TD3 with prioritized replay (:mod:`policy_node.obstacle.per_td3`).
Networks: MLPs with two hidden layers, actor 100-100 (Table B.2.2.2), critic 256-256 (the
thesis's 500-500 costs ~4x the update time on this shared CPU), ReLU hidden units in both
(SB3 shares one activation; the thesis's actor uses tanh), tanh actor output whose last layer
starts at zero (the policy starts as a = 0: the baseline in RPL).
Table B.1: policy noise 0.2, memory 300000, batch 64, learning rate 1e-3 (the critic's; the
actor's is 1e-4, see ACTOR_LEARNING_RATE); max episode steps: see the env (300 here).
Other TD3 settings are SB3's defaults (gamma 0.99, tau 0.005, policy delay 2, noise clip 0.5),
one gradient step per environment step after 1000 warm-up steps, 20-step returns in the critic's
target (N_STEPS; TD3's is one-step, see N_STEPS for why). Exploration: Gaussian, sigma
0.2 -> 0.1 linear over the run (Table B.1's 0.5 -> 0.3 is ``--noise 0.5 0.3``; see
EXPLORATION_NOISE for why not the default), plus random actions held for 15-60 steps
(:mod:`policy_node.obstacle.exploration`; ``--gaussian-only`` leaves them out).

Outputs under ``out_dir``: ``model.zip``, ``episodes.csv`` (every training episode: env steps,
return, length, success, collision, final distance, the four reward terms), ``train.json``
(settings, the RMP space's gains, encoder, wall time, best validation), SB3's ``progress.csv``,
``evaluations.csv`` and ``best_model.zip`` (deterministic validation every ``eval_every`` steps on
episodes VALIDATION_SEED0 + i, disjoint from the held-out evaluation's), and ``checkpoints/``: at the
first episode end after every ``checkpoint_every`` steps, the model, its replay buffer and the
callback's state (:func:`save_checkpoint`), the last one only. ``resume`` continues a killed run
from it (:func:`load_checkpoint`) to ``total_steps``; the resumed part starts a fresh episode with
the environments' seeds from the start, so it is not the same run as one never stopped.
"""
from __future__ import annotations

import csv
import json
import os
import re
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from sim_bridge.obstacles import KINDS

if TYPE_CHECKING:
    from stable_baselines3 import TD3

    from controller_node.config import ControllerConfig
    from policy_node.obstacle.env import PandaObstacleEnv
    from policy_node.obstacle.exploration import HeldRandomActionNoise
    from policy_node.obstacle.per_td3 import PERTD3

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
# The actor learns at a tenth of the critic's rate (DDPG's 1e-4 / 1e-3; Table B.1 gives one rate,
# 1e-3): at 1e-3 both RPL and VL actors saturated within 40 k steps, +-1 on every joint from the
# first step, and drove the TCP away from the goal in the validation episodes looked at.
ACTOR_LEARNING_RATE = 1e-4
# Critic burn-in (residual policy learning, Silver et al. 2018): the actor (a = 0 at the start)
# is not updated for the first ACTOR_STARTS env steps. Without it, the RPL and VL actors were
# at +-1 on most joints by 10 k steps (actor lr 1e-4) and drove the TCP away from the goal.
ACTOR_STARTS = 20_000
POLICY_KWARGS = {"net_arch": {"pi": [100, 100], "qf": [256, 256]}}
# Gaussian exploration noise, sigma at the start and at the end of training. Table B.1 gives
# 0.5 -> 0.3; in this RMP space (0.5 rad of reactive displacement per unit action, stiffness
# 100 s^-2) white noise of sigma 0.5 alone turns a scripted detour that succeeds on 19 of 20
# episodes into 0 of 20 (85 % collisions; sigma 0.2: 65 %, 0.1: 90 % success), so nothing the
# critic sees succeeds. Table B.1's stays selectable (--noise 0.5 0.3).
EXPLORATION_NOISE = (0.2, 0.1)
# Temporally extended random actions, with the Gaussian noise (policy_node.obstacle.exploration).
HELD_ACTIONS = {"start_prob": 0.5, "step_prob": 0.01, "steps": (15, 60)}
# n-step returns in the critic's target (PrioritizedReplayBuffer over SB3's NStepReplayBuffer). With
# TD3's one-step target, RPL never learned (0 % in every run): after the 20 k-step burn-in its critic
# valued every action at the start of an episode alike (Q ~ -5 for a = 0, whose episodes return
# -1.9, and for a scripted detour, whose episodes return +193), the value of the few successes (5 of
# 240 episodes) not yet propagated back the ~100 steps (1.7 s at 60 Hz) from the goal to the detour;
# the actor then climbed that critic's noise to +-1 and away from the goal. With 20-step returns, RPL reached 100 %
# validation success at 80 k steps (seed 0).
N_STEPS = 20
VALIDATION_SEED0 = 2_000_000  # deterministic checks during training; held-out evaluation uses 1_000_000+
PER = {"alpha": 0.6, "beta0": 0.4}
MODES = {"RPL": True, "VL": False}  # mode -> the RMP goal attractor (baseline) on
TERMS = ("collide", "goal", "dist", "control")
RMP_SETTINGS = ("rmp_action_scale", "rmp_goal_gain", "rmp_goal_damping", "rmp_reactive_gain",
                "rmp_reactive_damping", "rmp_limit_damping", "rmp_limit_sigma", "rmp_limit_barrier", "rmp_rate")


@dataclass
class ObstacleTrainConfig:
    mode: str = "RPL"
    seed: int = 0
    total_steps: int = 20_000
    n_obstacles: int = 1
    obstacle_layout: str = "centred"  # where the first obstacle sits (sim_bridge.obstacles.LAYOUTS)
    # The obstacle kinds drawn (sim_bridge.obstacles.KINDS); two of them: the unseen-shape test.
    obstacle_shapes: tuple[str, ...] = KINDS
    encoder_weights: str | None = None  # None: the shipped weights if present, else fresh
    threads: int = 1
    learning_starts: int = TD3_HYPERPARAMETERS["learning_starts"]
    exploration_noise: tuple[float, float] = EXPLORATION_NOISE
    eval_every: int = 10_000  # env steps between deterministic validation runs (0: none)
    eval_episodes: int = 10
    held_actions: bool = True  # False: Gaussian noise only (Table B.1)
    # True: held random actions replace the actor's action (ez-greedy); False: added to it. On seed 0
    # at 200 k steps VL reached 65 % added and 0 % replaced, RPL 0 % either way (docs/results.md).
    held_replace: bool = False
    # Held actions fade out linearly over release * their held length instead of stopping at once.
    held_release: float = 0.0
    n_steps: int = N_STEPS  # 1: TD3's one-step target
    actor_starts: int = ACTOR_STARTS
    checkpoint_every: int = 10_000  # env steps between checkpoints with the replay buffer (0: none)
    resume: bool = False  # continue from the run's last checkpoint (a fresh run if there is none)

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ValueError(f"mode must be RPL or VL, got {self.mode!r}")
        from sim_bridge.obstacles import LAYOUTS, check_shapes
        if self.obstacle_layout not in LAYOUTS:
            raise ValueError(f"obstacle_layout must be one of {', '.join(LAYOUTS)}, got {self.obstacle_layout!r}")
        self.obstacle_shapes = check_shapes(self.obstacle_shapes)
        if self.total_steps < 1:
            raise ValueError("total_steps must be positive")
        if len(self.exploration_noise) != 2 or not all(0 <= s < 2 for s in self.exploration_noise):
            raise ValueError(f"exploration_noise must be two sigmas in [0, 2), got {self.exploration_noise}")
        if self.eval_every < 0 or self.eval_episodes < 1 or self.actor_starts < 0 or self.checkpoint_every < 0:
            raise ValueError("eval_every, checkpoint_every and actor_starts must be >= 0 and eval_episodes >= 1")
        if self.n_steps < 1 or not 0 <= self.held_release <= 10:
            raise ValueError(f"n_steps must be >= 1 and held_release in [0, 10], got {self.n_steps}, {self.held_release}")
        self.exploration_noise = tuple(float(s) for s in self.exploration_noise)


def rmp_settings(config: ControllerConfig) -> dict:
    """The RMP space's gains and action scale a policy was trained with (the controller must run
    the same at deployment: :func:`policy_node.obstacle.runtime.deployment_requirements`)."""
    return {name: float(getattr(config, name)) for name in RMP_SETTINGS}


def zero_output_layer(model: TD3) -> None:
    """Start the actor at a = 0 everywhere: the RMP baseline itself in RPL (as residual policy
    learning does, Silver et al. 2018), at rest in VL. Its last layer still learns (its gradient
    is the hidden activations), the layers below once it is non-zero."""
    import torch
    with torch.no_grad():
        for actor in (model.actor, model.actor_target):
            last = [m for m in actor.mu if isinstance(m, torch.nn.Linear)][-1]
            last.weight.zero_()
            last.bias.zero_()


def make_env(config: ObstacleTrainConfig, seed: int) -> PandaObstacleEnv:
    from policy_node.obstacle.env import PandaObstacleEnv
    return PandaObstacleEnv(n_obstacles=config.n_obstacles, baseline=MODES[config.mode], seed=seed,
                            encoder_weights=config.encoder_weights, obstacle_layout=config.obstacle_layout,
                            obstacle_shapes=config.obstacle_shapes)


CHECKPOINT = re.compile(r"td3_(\d+)_steps\.zip")


def save_checkpoint(model: PERTD3, out_dir: Path, state: dict) -> Path:
    """``checkpoints/td3_<N>_steps.zip`` with ``td3_replay_buffer_<N>.pkl`` and ``td3_state_<N>.json``
    beside it; the zip is written last (its presence marks a whole checkpoint) and older ones go."""
    folder = Path(out_dir) / "checkpoints"
    folder.mkdir(parents=True, exist_ok=True)
    n = int(model.num_timesteps)
    model.save_replay_buffer(folder / f"td3_replay_buffer_{n}.pkl.tmp")
    os.replace(folder / f"td3_replay_buffer_{n}.pkl.tmp", folder / f"td3_replay_buffer_{n}.pkl")
    (folder / f"td3_state_{n}.json").write_text(json.dumps({**state, "steps": n}) + "\n")
    model.save(folder / f"td3_{n}_steps.tmp.zip", exclude=["replay_buffer"])
    os.replace(folder / f"td3_{n}_steps.tmp.zip", folder / f"td3_{n}_steps.zip")
    for old in folder.iterdir():
        m = re.search(r"_(\d+)(_steps)?\.(zip|pkl|json)$", old.name)
        if m and int(m.group(1)) < n:
            old.unlink()
    return folder / f"td3_{n}_steps.zip"


def last_checkpoint(out_dir: Path) -> int | None:
    found = [int(m.group(1)) for p in (Path(out_dir) / "checkpoints").glob("td3_*_steps.zip")
             if (m := CHECKPOINT.fullmatch(p.name))]
    return max(found) if found else None


def load_checkpoint(out_dir: Path, env: PandaObstacleEnv, steps: int | None = None) -> tuple[PERTD3, dict]:
    """(model with its replay buffer, callback state) of the run's checkpoint at ``steps`` (default: the last)."""
    from policy_node.obstacle.per_td3 import PERTD3

    n = last_checkpoint(out_dir) if steps is None else steps
    if n is None:
        raise FileNotFoundError(f"{out_dir}: no checkpoint to resume from")
    folder = Path(out_dir) / "checkpoints"
    model = PERTD3.load(folder / f"td3_{n}_steps.zip", env=env, device="cpu")
    model.load_replay_buffer(folder / f"td3_replay_buffer_{n}.pkl")
    # Checkpoints are taken at episode ends: the resumed run starts a new episode.
    model._last_obs = None
    return model, json.loads((folder / f"td3_state_{n}.json").read_text())


# What a resumed run may change: its budget and how it is run, not what it learns from.
RESUME_MAY_CHANGE = ("total_steps", "resume", "threads", "eval_every", "eval_episodes", "checkpoint_every")


def check_resumable(saved: dict | None, config: ObstacleTrainConfig, out_dir: Path) -> None:
    """ValueError naming the settings a resumed run would change against its checkpoint's (a checkpoint
    written before checkpoints carried their settings passes unchecked)."""
    if saved is None:
        return
    now = json.loads(json.dumps(asdict(config)))  # tuples as the JSON's lists
    changed = sorted(k for k in set(saved) | set(now)
                     if k not in RESUME_MAY_CHANGE and saved.get(k) != now.get(k))
    if changed:
        raise ValueError(f"{out_dir}: cannot resume with other settings than its checkpoint's: "
                         + ", ".join(f"{k} {saved.get(k)!r} -> {now.get(k)!r}" for k in changed))


def _keep_rows(path: Path, steps: int) -> None:
    """Drop the CSV rows logged after ``steps`` (they are trained again on resume)."""
    lines = path.read_text().splitlines(keepends=True) if path.is_file() else []
    path.write_text("".join(lines[:1] + [r for r in lines[1:] if int(float(r.split(",", 1)[0])) <= steps]))


def _callbacks(out_dir: Path, config: ObstacleTrainConfig, noise: HeldRandomActionNoise,
               validation_env: PandaObstacleEnv | None, state: dict | None = None):
    from stable_baselines3.common.callbacks import BaseCallback
    from tqdm import tqdm

    from policy_node.obstacle.evaluation import run_episodes

    class EpisodeLog(BaseCallback):
        """A CSV row per training episode, the exploration-noise schedule, a tqdm bar, and every
        ``eval_every`` steps a deterministic validation run (``evaluations.csv``) that keeps the
        best policy so far (success rate, then return) as ``best_model.zip``."""

        def _on_training_start(self) -> None:
            mode = "a" if state is not None else "w"
            self._file = open(out_dir / "episodes.csv", mode, newline="")
            self._csv = csv.writer(self._file)
            if state is None:
                self._csv.writerow(["timesteps", "return", "length", "success", "collision", "final_distance",
                                    *(f"r_{t}" for t in TERMS)])
            self._bar = tqdm(total=config.total_steps, unit="step", desc=f"obstacle/{config.mode}/s{config.seed}",
                             file=sys.stderr, mininterval=10.0, dynamic_ncols=True)
            self._ret, self._len, self._terms = 0.0, 0, dict.fromkeys(TERMS, 0.0)
            self._recent: list[int] = list(state["recent"]) if state else []
            self.best: dict | None = state["best"] if state else None
            self._next_checkpoint = (state["steps"] if state else 0) + config.checkpoint_every
            self._eval_file = open(out_dir / "evaluations.csv", mode, newline="")
            self._eval_csv = csv.writer(self._eval_file)
            if state is None:
                self._eval_csv.writerow(["timesteps", "success_rate", "collision_rate", "near_goal_rate", "mean_return"])

        def _validate(self) -> None:
            result = run_episodes(validation_env, lambda obs: self.model.predict(obs, deterministic=True)[0],
                                  config.eval_episodes, seed0=VALIDATION_SEED0)
            row = {"timesteps": int(self.num_timesteps), **{k: result[k] for k in
                   ("success_rate", "collision_rate", "near_goal_rate", "mean_return")}}
            self._eval_csv.writerow([row["timesteps"], f"{row['success_rate']:.1f}", f"{row['collision_rate']:.1f}",
                                     f"{row['near_goal_rate']:.1f}", f"{row['mean_return']:.3f}"])
            self._eval_file.flush()
            key = (row["success_rate"], row["mean_return"])
            if self.best is None or key > (self.best["success_rate"], self.best["mean_return"]):
                self.best = row
                self.model.save(out_dir / "best_model.zip", exclude=["replay_buffer"])

        def _on_step(self) -> bool:
            frac = min(1.0, self.num_timesteps / config.total_steps)
            start, end = config.exploration_noise
            noise.sigma = start + (end - start) * frac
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
                if config.checkpoint_every and self.num_timesteps >= self._next_checkpoint:
                    save_checkpoint(self.model, out_dir, {"best": self.best, "recent": self._recent,
                                                          "config": asdict(config)})
                    while self._next_checkpoint <= self.num_timesteps:
                        self._next_checkpoint += config.checkpoint_every
            if config.eval_every and self.num_timesteps % config.eval_every == 0:
                self._validate()
            return True

        def _on_training_end(self) -> None:
            self._file.close()
            self._eval_file.close()
            self._bar.close()

    return EpisodeLog()


def build_model(config: ObstacleTrainConfig, env: PandaObstacleEnv) -> tuple[PERTD3, HeldRandomActionNoise]:
    """A new PER-TD3 model and its exploration noise, the actor starting at a = 0."""
    from policy_node.obstacle.exploration import HeldRandomActionNoise
    from policy_node.obstacle.per_td3 import PERTD3, PrioritizedReplayBuffer

    held = HELD_ACTIONS if config.held_actions else {"start_prob": 0.0, "step_prob": 0.0}
    noise = HeldRandomActionNoise(7, config.exploration_noise[0], seed=config.seed, replace=config.held_replace,
                                  release=config.held_release, **held)
    model = PERTD3("MlpPolicy", env, seed=config.seed, verbose=0, device="cpu", action_noise=noise,
                   policy_kwargs=POLICY_KWARGS, replay_buffer_class=PrioritizedReplayBuffer,
                   replay_buffer_kwargs={"alpha": PER["alpha"], "beta0": PER["beta0"], "n_steps": config.n_steps,
                                         "gamma": TD3_HYPERPARAMETERS["gamma"]},
                   beta0=PER["beta0"], beta_steps=config.total_steps, actor_learning_rate=ACTOR_LEARNING_RATE,
                   actor_starts=config.actor_starts,
                   **dict(TD3_HYPERPARAMETERS, learning_starts=config.learning_starts))
    zero_output_layer(model)
    return model, noise


def train(config: ObstacleTrainConfig, out_dir: Path, command: str = "") -> Path:
    """Train one policy (or resume it from its last checkpoint); returns the path of ``model.zip``."""
    import torch
    from stable_baselines3.common.logger import configure

    torch.set_num_threads(config.threads)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    env = make_env(config, config.seed)
    validation_env = make_env(config, config.seed + 1) if config.eval_every else None
    resumed = last_checkpoint(out_dir) if config.resume else None
    state = None
    if resumed is not None:
        model, state = load_checkpoint(out_dir, env, resumed)
        check_resumable(state.get("config"), config, out_dir)
        noise = model.action_noise
        _keep_rows(out_dir / "episodes.csv", resumed)
        _keep_rows(out_dir / "evaluations.csv", resumed)
    else:
        model, noise = build_model(config, env)
    model.set_logger(configure(str(out_dir), ["csv"]))
    start = time.time()
    callback = _callbacks(out_dir, config, noise, validation_env, state)
    model.learn(total_timesteps=config.total_steps - (resumed or 0), callback=callback,
                reset_num_timesteps=resumed is None)
    wall = time.time() - start
    path = out_dir / "model.zip"
    model.save(path, exclude=["replay_buffer"])
    record = {
        "config": asdict(config), "baseline": MODES[config.mode], "steps": int(model.num_timesteps),
        **({"resumed_from": resumed} if resumed is not None else {}),
        "env": {"id": "PandaObstacle-v0", "observation_dim": env.obs_dim, "latent_dim": env.latent_dim,
                "policy_hz": env.policy_hz, "control_hz": env.control_hz, "max_episode_steps": env.max_episode_steps,
                "hold_steps": env.hold_steps, "goal_radius": env.goal_radius,
                "robot_rate_limit": env.robot_rate_limit},
        "controller": rmp_settings(env.controller.config),
        "encoder": env.encoder_info,
        "td3": dict(TD3_HYPERPARAMETERS, actor_learning_rate=ACTOR_LEARNING_RATE, actor_starts=config.actor_starts), "policy_kwargs": POLICY_KWARGS,
        "exploration_noise": list(config.exploration_noise), "exploration": repr(noise),
        "prioritized_replay": PER,
        "best_validation": callback.best,
        "wall_time_s": round(wall, 1), "steps_per_s": round((model.num_timesteps - (resumed or 0)) / wall, 2),
        "command": command,
    }
    (out_dir / "train.json").write_text(json.dumps(record, indent=2) + "\n")
    env.close()
    if validation_env is not None:
        validation_env.close()
    return path


def read_episodes(out_dir: Path) -> dict[str, np.ndarray]:
    with open(Path(out_dir) / "episodes.csv") as f:
        reader = csv.DictReader(f)
        rows = list(reader)
    return {k: np.array([float(r[k]) for r in rows]) for k in reader.fieldnames or ()}
