"""clas_train: CLAS (latent model + SAC on the latent policies), LASER or a SAC baseline on dual-arm-lift or four-arm-lift.

    clas_train --scene dual-arm-lift --method clas|laser|single|full_dec|shared_q --preset smoke --seed 0 \
        --run-dir runs/clas/dual_s0

Schedule (§8.3): ``warmup_steps`` steps of uniform random actions during which only the latent action
model is trained (one ELBO step per environment step once the replay holds a batch), then the policies
act and every step makes one ELBO step and one SAC step, all on batches from the one replay.

A run directory holds config.json, checkpoint.pt (networks, optimisers, replay, every random state; written
at episode ends), evaluations.json, episodes.json and episodes.csv (as of the checkpoint), TensorBoard logs
(tb/) and, once the budget is trained, train.json. Starting a run in a directory with a checkpoint resumes
it: the resumed run makes the same updates as one never stopped.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import os
import shlex
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from clas.config import CONTROLS, METHODS, SMOKE_CHANGES, SMOKE_HIDDEN, ClasConfig, LatentModelConfig, scene_config
from clas.deployed_env import DeployedLiftEnv
from clas.envs import CENTRAL_KEY, SCENES, MultiPandaLiftEnv, agent_keys, make_env
from clas.replay import ReplayBuffer
from clas.baselines import RawSacLearner
from clas.laser import LaserLearner
from clas.sac import ClasLearner
from policy_node.episode_loop import EpisodeLoop

CHECKPOINT = "checkpoint.pt"
# The networks (no replay, no optimiser state) at the evaluation with the highest mean return so far, as
# SB3's EvalCallback keeps best_model.zip: SAC's evaluation returns swing between near 0 and 350 from one
# evaluation to the next on these tasks (docs/clas.md), so the last networks are a lottery. The choice is
# made on cfg.eval_episodes episodes, so a best policy's own evaluation on those seeds is optimistic.
BEST = "best.pt"
TRAIN_RECORD = "train.json"  # written when a run has trained its budget
EVAL_SEED = 10_000  # evaluation episodes use seeds EVAL_SEED + k, the same at every evaluation


def setup_torch(threads: int | None = None) -> None:
    # Small dense nets on this CPU slow down sharply on denormals (issue 22); flush them.
    torch.set_flush_denormal(True)
    if threads is not None:
        torch.set_num_threads(threads)


def config_to_dict(cfg: ClasConfig) -> dict[str, Any]:
    return dataclasses.asdict(cfg)


def config_from_dict(d: dict[str, Any]) -> ClasConfig:
    return ClasConfig(**{**d, "model": LatentModelConfig(**d["model"])})


def training_env(cfg: ClasConfig) -> MultiPandaLiftEnv | DeployedLiftEnv:
    """The environment of ``cfg.control``: velocity actuators, or the deployment's controllers."""
    if cfg.control == "controller":
        return DeployedLiftEnv(cfg.scene, max_episode_steps=cfg.max_episode_steps)
    return make_env(cfg.scene, max_episode_steps=cfg.max_episode_steps, physics_dt=cfg.physics_dt)


class Trainer(EpisodeLoop):
    """One CLAS or baseline run: the environment loop, SAC and the latent model's updates, evaluations,
    checkpoints with the replay."""

    checkpoint_name = CHECKPOINT

    def __init__(self, cfg: ClasConfig, run_dir: Path | None = None, tensorboard: bool = True,
                 progress: bool = True, device: str = "cpu") -> None:
        setup_torch()
        self.cfg, self.run_dir = cfg, run_dir
        torch.manual_seed(cfg.seed)
        self.env, self.eval_env = training_env(cfg), training_env(cfg)
        self.keys = agent_keys(self.env.n_arms)
        learners = {"clas": ClasLearner, "laser": LaserLearner}
        self.learner: ClasLearner | RawSacLearner = learners.get(cfg.method, RawSacLearner)(cfg, device)
        m = cfg.model
        self.replay = ReplayBuffer(m.n_agents, m.agent_obs_dim, m.central_obs_dim, m.agent_action_dim,
                                   cfg.replay_capacity, cfg.seed)
        self.rng = np.random.default_rng(cfg.seed + 1)
        self.steps = self.episodes = self.next_eval = 0
        self.evaluations: list[dict[str, Any]] = []
        self.episode_log: list[dict[str, float]] = []  # per training episode: steps, return, success
        self.progress, self.writer = progress, None
        self.resumed_from: int | None = None  # env steps of the checkpoint this trainer started from
        if run_dir is not None:
            run_dir.mkdir(parents=True, exist_ok=True)
            if (run_dir / CHECKPOINT).exists():
                self.load(run_dir / CHECKPOINT)
            else:
                (run_dir / "config.json").write_text(json.dumps(config_to_dict(cfg), indent=1) + "\n")
            if tensorboard:
                from torch.utils.tensorboard import SummaryWriter
                # purge_step drops what a killed run logged after its last checkpoint.
                self.writer = SummaryWriter(str(run_dir / "tb"), purge_step=self.steps)

    def _split(self, obs: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        return np.stack([obs[k] for k in self.keys]), obs[CENTRAL_KEY]

    def _tensors(self, agent_obs: np.ndarray, central_obs: np.ndarray) -> tuple[torch.Tensor, torch.Tensor]:
        dev = self.learner.device
        return torch.as_tensor(agent_obs, device=dev)[None], torch.as_tensor(central_obs, device=dev)[None]

    def run_episode(self) -> dict[str, float]:
        obs, _ = self.env.reset(seed=int(self.rng.integers(2**31)))
        agent_obs, central_obs = self._split(obs)
        total, metrics, done = 0.0, {}, False
        while not done:
            if self.steps < self.cfg.warmup_steps:
                action = self.rng.uniform(-1.0, 1.0, self.env.action_space.shape).astype(np.float32)
            else:
                action = self.learner.act(*self._tensors(agent_obs, central_obs), sample=True)[0].cpu().numpy()
            obs, reward, terminated, truncated, info = self.env.step(action)
            next_agent_obs, next_central_obs = self._split(obs)
            self.replay.add(agent_obs, central_obs, action, reward, next_agent_obs, next_central_obs, terminated)
            agent_obs, central_obs, total = next_agent_obs, next_central_obs, total + reward
            self.steps += 1
            done = terminated or truncated
            if len(self.replay) >= self.cfg.batch_size:
                b = self.replay.sample(self.cfg.batch_size, self.learner.device)
                metrics = self.learner.update_model(b.agent_obs, b.central_obs, b.action)
                if self.steps > self.cfg.warmup_steps:
                    metrics |= self.learner.update_sac(b.agent_obs, b.central_obs, b.action, b.reward,
                                                       b.next_agent_obs, b.next_central_obs, b.not_done)
        self.episodes += 1
        return {"train/episode_return": total, "train/success": float(info["is_success"]), **metrics}

    def evaluate(self, episodes: int | None = None, mask_central: bool = False,
                 disturbance: tuple[float, float] | None = None) -> dict[str, Any]:
        """Deterministic policies (tanh of the means) on fixed seeds: returns and final-step success;
        ``disturbance``: Fig. 8.6's random force on the pot (``MultiPandaLiftEnv.set_disturbance``)."""
        self.eval_env.set_disturbance(disturbance)
        try:
            result = self._evaluate(episodes or self.cfg.eval_episodes, mask_central)
        finally:
            self.eval_env.set_disturbance(None)
        return {**result, "disturbance": disturbance}

    def _evaluate(self, episodes: int, mask_central: bool) -> dict[str, Any]:
        returns, successes, unstable = [], [], 0
        for k in range(episodes):
            obs, _ = self.eval_env.reset(seed=EVAL_SEED + k)
            total, done = 0.0, False
            while not done:
                a = self.learner.act(*self._tensors(*self._split(obs)), sample=False, mask_central=mask_central)
                obs, reward, terminated, truncated, info = self.eval_env.step(a[0].cpu().numpy())
                total, done = total + reward, terminated or truncated
            returns.append(total)
            successes.append(bool(info["is_success"]))
            unstable += bool(info["unstable"])
        return {"steps": self.steps, "mean_return": float(np.mean(returns)), "std_return": float(np.std(returns)),
                "success_rate": float(np.mean(successes)), "returns": returns, "mask_central": mask_central,
                "unstable_episodes": unstable}

    @property
    def step_count(self) -> int:
        return self.steps

    def train(self, total_steps: int | None = None, max_episodes: int | None = None) -> list[dict[str, Any]]:
        """Whole episodes until ``total_steps`` (or ``max_episodes`` more); evaluates at the first episode end
        past each ``eval_every_steps``, checkpoints every ``checkpoint_every_episodes`` episodes."""
        return self.run_loop(total_steps or self.cfg.total_steps, max_episodes, self.cfg.eval_every_steps,
                             self.cfg.checkpoint_every_episodes)

    def on_episode(self, info: dict[str, Any]) -> None:
        self.episode_log.append({"steps": self.steps, "return": info["train/episode_return"],
                                 "success": info["train/success"]})
        self.log(info)

    def on_evaluation(self, result: dict[str, Any]) -> None:
        if self.run_dir is not None and result["mean_return"] > self._kept_best():
            self.save_best(self.run_dir / BEST, result)
        self.log({"eval/mean_return": result["mean_return"], "eval/success_rate": result["success_rate"]})

    def postfix(self, info: dict[str, Any]) -> dict[str, str]:
        return {"ret": f"{info['train/episode_return']:.1f}", "sac": str(self.learner.sac_updates)}

    # -- checkpoints --------------------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        return {"config": config_to_dict(self.cfg), "learner": self.learner.state_dict(),
                "replay": self.replay.state_dict(), "rng": self.rng.bit_generator.state,
                "torch_rng": torch.get_rng_state(), "steps": self.steps, "episodes": self.episodes,
                "next_eval": self.next_eval, "evaluations": self.evaluations, "episode_log": self.episode_log}

    def save(self, path: Path) -> None:
        """Written beside and renamed, so a kill mid-write leaves the previous checkpoint whole."""
        tmp = path.with_suffix(".tmp")
        torch.save(self.state_dict(), tmp)
        os.replace(tmp, path)
        # episodes.csv (env steps first) is what the sweep runner reads a run's progress from.
        csv_rows = "steps,return,success\n" + "".join(f"{e['steps']},{e['return']:.6g},{e['success']:g}\n"
                                                      for e in self.episode_log)
        for name, text in (("evaluations.json", json.dumps(self.evaluations, indent=1) + "\n"),
                           ("episodes.json", json.dumps(self.episode_log, indent=1) + "\n"),
                           ("episodes.csv", csv_rows)):
            out = path.parent / name
            out.with_suffix(".tmp").write_text(text)
            os.replace(out.with_suffix(".tmp"), out)

    def _kept_best(self) -> float:
        """The mean return of the networks in best.pt (-inf without one: a run begun before best.pt
        existed keeps its best from its first evaluation after resuming)."""
        path = self.run_dir / BEST
        if not path.is_file():
            return -np.inf
        return float(torch.load(path, map_location="cpu", weights_only=False)["evaluation"]["mean_return"])

    def save_best(self, path: Path, evaluation: dict[str, Any]) -> None:
        tmp = path.with_suffix(".tmp")
        torch.save({"config": config_to_dict(self.cfg), "learner": self.learner.state_dict(), "steps": self.steps,
                    "evaluation": evaluation}, tmp)
        os.replace(tmp, path)

    def load_networks(self, path: Path) -> int:
        """The learner of ``path`` (a checkpoint or best.pt) without touching the replay or the schedule;
        returns the environment steps it was saved at."""
        state = torch.load(path, map_location=self.learner.device, weights_only=False)
        if config_from_dict(state["config"]).model != self.cfg.model or state["config"]["method"] != self.cfg.method:
            raise ValueError(f"{path} holds networks of another model or method")
        self.learner.load_state_dict(state["learner"])
        return int(state["steps"])

    def load(self, path: Path) -> None:
        state = torch.load(path, map_location=self.learner.device, weights_only=False)
        # The budget may grow between sessions; everything else must match.
        saved = config_from_dict(state["config"])
        if dataclasses.replace(saved, total_steps=max(self.cfg.total_steps, saved.warmup_steps)) != self.cfg:
            raise ValueError(f"{path} was written by a run of another configuration")
        self.learner.load_state_dict(state["learner"])
        self.replay.load_state_dict(state["replay"])
        self.rng.bit_generator.state = state["rng"]
        torch.set_rng_state(state["torch_rng"])
        self.steps, self.episodes = int(state["steps"]), int(state["episodes"])
        self.next_eval, self.evaluations = int(state["next_eval"]), list(state["evaluations"])
        self.episode_log = list(state["episode_log"])
        self.resumed_from = self.steps


def build_config(args: argparse.Namespace) -> ClasConfig:
    changes: dict[str, Any] = {"seed": args.seed, "method": args.method}
    n_agents = SCENES[args.scene][1]
    if args.preset == "smoke":
        changes |= SMOKE_CHANGES
        changes["model"] = LatentModelConfig(n_agents=n_agents, hidden_dim=SMOKE_HIDDEN)
    if args.steps is not None:
        changes["total_steps"] = args.steps
    if args.warmup is not None:
        changes["warmup_steps"] = args.warmup
    if args.episode_steps is not None:
        changes["max_episode_steps"] = args.episode_steps
    if args.physics_dt is not None:
        changes["physics_dt"] = args.physics_dt
    if args.control != "actuators":
        changes["control"] = args.control
    return scene_config(args.scene, **changes)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="clas_train", description=__doc__.split("\n\n")[0])
    p.add_argument("--scene", choices=sorted(SCENES), default="dual-arm-lift")
    p.add_argument("--preset", choices=("thesis", "smoke"), default="thesis",
                   help="thesis: 100k warm-up steps, batch 256, width 256; smoke: minutes on a CPU")
    p.add_argument("--method", choices=METHODS, default="clas", help="CLAS, LASER or a SAC baseline (§8.4.2)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--steps", type=int, default=None, help="environment steps in all")
    p.add_argument("--warmup", type=int, default=None, help="random-action steps that train only the latent model")
    p.add_argument("--episode-steps", type=int, default=None, help="episode length (the thesis's: 500)")
    p.add_argument("--physics-dt", type=float, default=None, help="MuJoCo step in s (default: the scene's 0.002)")
    p.add_argument("--control", choices=CONTROLS, default="actuators",
                   help="actuators: MuJoCo's velocity actuators; controller: the deployment's 1 kHz JV controllers "
                        "with their safety layer (clas.deployed_env), ~20x slower")
    p.add_argument("--run-dir", type=Path, required=True)
    p.add_argument("--device", default="cpu", help="cpu or cuda")
    p.add_argument("--threads", type=int, default=1, help="torch CPU threads")
    p.add_argument("--no-progress", action="store_true")
    a = p.parse_args(argv)
    if a.device.startswith("cuda") and not torch.cuda.is_available():
        p.error("--device cuda: no CUDA device visible to torch")
    setup_torch(a.threads)
    trainer = Trainer(build_config(a), a.run_dir, progress=not a.no_progress, device=a.device)
    start = time.time()
    evaluations = trainer.train()
    last = evaluations[-1] if evaluations else None
    record = {"command": "clas_train " + shlex.join(sys.argv[1:] if argv is None else argv),
              "run_dir": str(a.run_dir), "steps": trainer.steps, "episodes": trainer.episodes,
              "model_updates": trainer.learner.model_updates, "sac_updates": trainer.learner.sac_updates,
              "resumed_from": trainer.resumed_from, "wall_s": round(time.time() - start, 1),
              "last_eval": last and {k: last[k] for k in ("steps", "mean_return", "success_rate")}}
    # Written once the budget is trained: the sweep runner's sign that the training is done.
    (a.run_dir / TRAIN_RECORD).write_text(json.dumps(record, indent=1) + "\n")
    print(json.dumps(record))
    return 0


if __name__ == "__main__":
    sys.exit(main())
