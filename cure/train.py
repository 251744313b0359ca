"""cure_train: SAC-AE, CURL or CuRe on one DeepMind Control task, resumable from its run directory.

    python -m cure.train --algo cure --srl rae --task reacher_easy --preset reduced --seed 0 \
        --steps 20000 --run-dir runs/cure/reacher_easy_cure_rae_s0

A run directory holds config.json, checkpoint.pt (networks, optimizers, replay, every random state),
evaluations.json (as of the checkpoint), episodes.csv (a row per training episode), the TensorBoard logs (tb/) and,
once the training has ended, model.pt (the final networks without the replay) and train.json (the command, the
counters, where it resumed from). Starting a run in a directory with a checkpoint resumes it: the resumed run makes
the same updates as one that was never stopped.
"""
from __future__ import annotations

import argparse
import dataclasses
import hashlib
import io
import json
import os
import pickle
import random
import shlex
import sys
from pathlib import Path

import numpy as np
import torch

from cure.config import ALGOS, PRESETS, SRL_MODELS, ACTION_REPEAT, CureConfig
from cure.envs import PixelEnv
from cure.learner import Learner
from cure.replay import CURIOUS, RANDOM, TASK, ReplayBuffer
from policy_node.episode_loop import EpisodeLoop

CHECKPOINT = "checkpoint.pt"
MODEL = "model.pt"  # the end of a training: the checkpoint without the replay (what cure.r1 and a sweep keep)
EPISODES = "episodes.csv"
EPISODE_COLUMNS = "env_steps,episode,episode_return,updates\n"


def setup_torch(threads: int | None = None) -> None:
    # Small-image updates ran 10-40x slower on this CPU when denormals were not flushed (issue 22).
    torch.set_flush_denormal(True)
    if threads is not None:
        torch.set_num_threads(threads)


class Trainer(EpisodeLoop):
    """The environment loop of Algorithm 1 with SAC-AE's schedule: `init_random_samples` random
    actions, then as many updates at once (SAC-AE's pretraining on them), then one update per step."""

    checkpoint_name, step_unit = CHECKPOINT, "env step"

    def __init__(self, config: CureConfig, run_dir: Path | None = None, tensorboard: bool = True,
                 progress: bool = True, init_srl: dict | None = None) -> None:
        setup_torch()
        self.config, self.run_dir = config, run_dir
        random.seed(config.seed)
        np.random.seed(config.seed)
        torch.manual_seed(config.seed)
        self.env = PixelEnv(config, seed=config.seed)
        self.eval_env = PixelEnv(config, seed=config.seed + 10_000)
        self.learner = Learner(config, self.env.obs_shape, self.env.action_dim)
        self.replay = ReplayBuffer(self.env.obs_shape, self.env.action_dim, config.replay_capacity, config.seed)
        self.rng = np.random.default_rng(config.seed + 1)
        self.env_steps = self.agent_steps = self.episodes = 0
        self.next_eval = 0
        self.evaluations: list[dict] = []
        self.resumed_from: int | None = None  # env steps of the checkpoint this trainer started from
        self.progress, self.writer = progress, None
        if run_dir is not None:
            run_dir.mkdir(parents=True, exist_ok=True)
            if (run_dir / CHECKPOINT).exists():
                self.load(run_dir / CHECKPOINT)
                # The episodes a killed run logged after its checkpoint are trained again.
                _truncate_episodes(run_dir / EPISODES, self.env_steps)
            elif (run_dir / MODEL).exists():
                raise ValueError(f"{run_dir} holds a finished run whose checkpoint (with the replay) was dropped: it "
                                 "cannot be continued, and a new run would overwrite it; use another run directory")
        if self.resumed_from is None:
            self._start_from(init_srl)
            if run_dir is not None:
                (run_dir / "config.json").write_text(json.dumps(dataclasses.asdict(config), indent=1) + "\n")
                (run_dir / EPISODES).write_text(EPISODE_COLUMNS)
        if run_dir is not None:
            if tensorboard:
                from torch.utils.tensorboard import SummaryWriter
                # purge_step drops what a killed run logged after its last checkpoint.
                self.writer = SummaryWriter(str(run_dir / "tb"), purge_step=self.env_steps)

    def _start_from(self, init_srl: dict | None) -> None:
        """A fresh run of a configuration with ``init_srl_sha256`` starts from those pretrained weights."""
        if bool(self.config.init_srl_sha256) != (init_srl is not None):
            raise ValueError("a run with init_srl_sha256 set needs its pretrained SRL weights (cure.train --init-srl), "
                             "and pretrained weights need the configuration's init_srl_sha256")
        if init_srl is not None:
            self.learner.load_pretrained_srl(init_srl)

    # Acting -------------------------------------------------------------------------------------
    def choose_action(self, obs: np.ndarray) -> tuple[np.ndarray, int]:
        """Algorithm 1: with probability p_c the curious policy acts, else the task policy. Table 5.1's
        pretraining: random_srl acts at random throughout, curious_srl with the curious policy alone."""
        c = self.config
        if self.agent_steps < c.init_random_samples or c.algo == "random_srl":
            return self.rng.uniform(self.env.action_low, self.env.action_high).astype(np.float32), RANDOM
        if not c.task_agent:
            return self.learner.act(obs, curious=True, sample=True), CURIOUS
        curious = self.learner.curious is not None and self.rng.random() < c.p_curious
        return self.learner.act(obs, curious=curious, sample=True), CURIOUS if curious else TASK

    def run_episode(self) -> dict[str, float]:
        obs, done, episode_return = self.env.reset(), False, 0.0
        metrics: dict[str, float] = {}
        while not done:
            action, actor = self.choose_action(obs)
            next_obs, reward, done = self.env.step(action)
            # A DMC episode ends at its time limit only: the last transition still bootstraps.
            self.replay.add(obs, action, reward, next_obs, False, actor)
            obs, episode_return = next_obs, episode_return + reward
            self.agent_steps += 1
            self.env_steps += self.config.action_repeat
            if self.agent_steps >= self.config.init_random_samples:
                n = self.config.init_random_samples if self.agent_steps == self.config.init_random_samples else 1
                for _ in range(n):
                    metrics = self.learner.update(self.replay.sample(self.config.batch_size, self.learner.device))
        self.episodes += 1
        return {"episode_return": episode_return, **metrics}

    def evaluate(self, episodes: int | None = None) -> dict[str, float]:
        """Mean return of the task policy's mean action ("the average reward" of Appendix A.2). A
        pretraining run has no task policy: its evaluation is the SRL loss (:meth:`srl_loss`)."""
        if not self.config.task_agent:
            return {"env_steps": self.env_steps, "srl_loss": self.srl_loss()}
        returns = []
        for _ in range(episodes or self.config.eval_episodes):
            obs, done, total = self.eval_env.reset(), False, 0.0
            while not done:
                obs, reward, done = self.eval_env.step(self.learner.act(obs, curious=False, sample=False))
                total += reward
            returns.append(total)
        return {"env_steps": self.env_steps, "mean_return": float(np.mean(returns)),
                "std_return": float(np.std(returns)), "returns": returns}

    def srl_loss(self, samples: int = 1024) -> float:
        """The mean per-sample SRL loss (the r_c of a CuRe update) of the newest ``samples`` observations in
        the replay under the current model, without a gradient step."""
        n = len(self.replay)
        ids = (self.replay.idx - 1 - np.arange(min(samples, n))) % self.replay.capacity
        with torch.no_grad():
            obs = torch.as_tensor(self.replay.next_obs[ids], device=self.learner.device)
            return float(self.learner.srl_loss_per_sample_of(obs).mean())

    # The loop ------------------------------------------------------------------------------------
    @property
    def step_count(self) -> int:
        return self.env_steps

    def train(self, total_env_steps: int | None = None, max_episodes: int | None = None) -> list[dict]:
        """Whole episodes until `total_env_steps` (or `max_episodes` more episodes); evaluates at the
        first episode end past each eval_every_env_steps, checkpoints every checkpoint_every_episodes."""
        return self.run_loop(total_env_steps or self.config.total_env_steps, max_episodes,
                             self.config.eval_every_env_steps, self.config.checkpoint_every_episodes)

    def on_episode(self, info: dict[str, float]) -> None:
        self.log(info)
        if self.run_dir is not None:
            with open(self.run_dir / EPISODES, "a") as f:
                f.write(f"{self.env_steps},{self.episodes},{info['episode_return']:.6g},{self.learner.updates}\n")

    def on_evaluation(self, result: dict) -> None:
        self.log({f"eval/{k}": result[k] for k in ("mean_return", "srl_loss") if k in result})

    def on_finish(self) -> None:
        self.save_model(self.run_dir / MODEL)

    def postfix(self, info: dict[str, float]) -> dict[str, str]:
        return {"ret": f"{info['episode_return']:.0f}", "updates": str(self.learner.updates)}

    # Checkpoints ---------------------------------------------------------------------------------
    def state_dict(self) -> dict:
        return {"config": dataclasses.asdict(self.config), "learner": self.learner.state_dict(),
                "replay": self.replay.state_dict(), "rng": self.rng.bit_generator.state,
                "torch_rng": torch.get_rng_state(), "env_random": self.env.random_state(),
                "eval_env_random": self.eval_env.random_state(), "env_steps": self.env_steps,
                "agent_steps": self.agent_steps, "episodes": self.episodes, "next_eval": self.next_eval,
                "evaluations": self.evaluations,
                "cuda_rng": torch.cuda.get_rng_state_all() if self.learner.device.type == "cuda" else None}

    def save(self, path: Path) -> None:
        """Written beside and renamed, so a kill mid-write leaves the previous checkpoint whole."""
        tmp = path.with_suffix(".tmp")
        torch.save(self.state_dict(), tmp)
        os.replace(tmp, path)
        # Rewritten whole from the checkpointed list, so a resumed run never repeats an evaluation.
        evals = path.parent / "evaluations.json"
        evals.with_suffix(".tmp").write_text(json.dumps(self.evaluations, indent=1) + "\n")
        os.replace(evals.with_suffix(".tmp"), evals)

    def save_model(self, path: Path) -> None:
        """The networks and counters without the replay and the random states: what an analysis of the
        trained run needs (cure.r1), at a small fraction of the checkpoint's size."""
        tmp = path.with_suffix(".tmp")
        torch.save({"config": dataclasses.asdict(self.config), "learner": self.learner.state_dict(),
                    "env_steps": self.env_steps, "agent_steps": self.agent_steps, "episodes": self.episodes,
                    "evaluations": self.evaluations}, tmp)
        os.replace(tmp, path)

    def load(self, path: Path) -> None:
        state = torch.load(path, map_location=self.learner.device, weights_only=False)
        saved = CureConfig(**state["config"])
        if dataclasses.replace(saved, total_env_steps=0, device="cpu") != dataclasses.replace(
                self.config, total_env_steps=0, device="cpu"):
            raise ValueError(f"{path} was written by a run of another configuration")
        self.learner.load_state_dict(state["learner"])
        self.replay.load_state_dict(state["replay"])
        self.rng.bit_generator.state = state["rng"]
        torch.set_rng_state(state["torch_rng"])
        if self.learner.device.type == "cuda" and state.get("cuda_rng") is not None:
            torch.cuda.set_rng_state_all(state["cuda_rng"])
        self.env.set_random_state(state["env_random"])
        self.eval_env.set_random_state(state["eval_env_random"])
        self.env_steps, self.agent_steps = int(state["env_steps"]), int(state["agent_steps"])
        self.episodes, self.next_eval = int(state["episodes"]), int(state["next_eval"])
        self.evaluations = list(state["evaluations"])
        self.resumed_from = self.env_steps


def _truncate_episodes(path: Path, env_steps: int) -> None:
    """Keep the header and the rows of the episodes that ended at most ``env_steps`` in."""
    if not path.is_file():
        path.write_text(EPISODE_COLUMNS)
        return
    rows = path.read_text().splitlines(keepends=True)[1:]
    kept = [r for r in rows if r.split(",", 1)[0].isdigit() and int(r.split(",", 1)[0]) <= env_steps]
    path.write_text(EPISODE_COLUMNS + "".join(kept))


def read_pretrained_srl(path: Path) -> tuple[dict, str]:
    """The encoder and SRL model of a pretraining run (its ``model.pt`` or ``checkpoint.pt``, or a file of
    :meth:`Learner.srl_state`), and the SHA-256 of the file, which the new run's configuration records."""
    try:
        data = Path(path).read_bytes()
        state = torch.load(io.BytesIO(data), map_location="cpu", weights_only=False)
    except (OSError, RuntimeError, pickle.UnpicklingError) as e:
        raise ValueError(f"--init-srl {path}: not a readable torch file ({e})") from e
    state = state.get("learner", state) if isinstance(state, dict) else None
    if not isinstance(state, dict) or not {"encoder", "srl"} <= state.keys():
        raise ValueError(f"--init-srl {path}: holds no encoder and SRL model (a cure.train model.pt or checkpoint.pt)")
    return {"encoder": state["encoder"], "srl": state["srl"]}, hashlib.sha256(data).hexdigest()


def build_config(args: argparse.Namespace) -> CureConfig:
    changes: dict[str, object] = {"algo": args.algo, "srl": args.srl, "task": args.task, "seed": args.seed,
                                  "device": args.device}
    if args.steps is not None:
        changes["total_env_steps"] = args.steps
    if args.p_c is not None:
        changes["p_curious"] = args.p_c
    if args.init_samples is not None:
        changes["init_random_samples"] = args.init_samples
    if args.eval_every is not None:
        changes["eval_every_env_steps"] = args.eval_every
    if args.checkpoint_every is not None:
        changes["checkpoint_every_episodes"] = args.checkpoint_every
    if getattr(args, "init_srl_sha256", ""):
        changes["init_srl_sha256"] = args.init_srl_sha256
    return PRESETS[args.preset].replace(**changes)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="cure_train", description=__doc__.split("\n\n")[0])
    p.add_argument("--algo", choices=ALGOS, default="cure")
    p.add_argument("--srl", choices=SRL_MODELS, default="rae")
    p.add_argument("--task", choices=sorted(ACTION_REPEAT), default="reacher_easy")
    p.add_argument("--preset", choices=sorted(PRESETS), default="thesis")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--steps", type=int, default=None, help="environment steps (action repeats counted)")
    p.add_argument("--p-c", type=float, default=None, help="probability that the curious policy acts")
    p.add_argument("--init-samples", type=int, default=None, help="random-action transitions before training")
    p.add_argument("--eval-every", type=int, default=None, help="environment steps between evaluations")
    p.add_argument("--checkpoint-every", type=int, default=None, help="episodes between checkpoints")
    p.add_argument("--init-srl", type=Path, default=None,
                   help="start the encoder and SRL model from a pretraining run's model.pt (Table 5.1)")
    p.add_argument("--run-dir", type=Path, required=True)
    p.add_argument("--device", default="cpu", help="cpu or cuda")
    p.add_argument("--threads", type=int, default=1, help="torch CPU threads")
    p.add_argument("--no-progress", action="store_true")
    return p


def main(argv: list[str] | None = None) -> int:
    p = build_parser()
    a = p.parse_args(argv)
    if a.device.startswith("cuda") and not torch.cuda.is_available():
        p.error("--device cuda: no CUDA device visible to torch")
    setup_torch(a.threads)
    init_srl = None
    if a.init_srl is not None:
        try:
            init_srl, a.init_srl_sha256 = read_pretrained_srl(a.init_srl)
        except ValueError as e:
            p.error(str(e))
    config = build_config(a)
    try:
        trainer = Trainer(config, a.run_dir, progress=not a.no_progress, init_srl=init_srl)
    except ValueError as e:
        p.error(str(e))
    evaluations = trainer.train()
    last = evaluations[-1] if evaluations else None
    record = {"run_dir": str(a.run_dir), "env_steps": trainer.env_steps, "agent_steps": trainer.agent_steps,
              "episodes": trainer.episodes, "updates": trainer.learner.updates, "resumed_from": trainer.resumed_from,
              "last_eval": last and {k: last[k] for k in ("env_steps", "mean_return", "std_return", "srl_loss")
                                     if k in last},
              "command": "cure_train " + shlex.join(sys.argv[1:] if argv is None else argv)}
    # The run's record of a finished training (a sweep reads where it resumed from; cure.r1 the counters).
    (a.run_dir / "train.json").write_text(json.dumps(record, indent=1) + "\n")
    print(json.dumps(record))
    return 0


if __name__ == "__main__":
    sys.exit(main())
