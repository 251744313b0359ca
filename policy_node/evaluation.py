"""Evaluation of a policy: success rate, ACC, ECV and NTE (thesis section 6.3).

Reach: a fixed grid of goals spanning the goal region of the simulator
(``REACH_GOAL_LOW``..``REACH_GOAL_HIGH``, 3 x 3 x 3 = 27 goals, corners
included), as the thesis evaluates on "a fixed grid of target goals that span
the feasible workspace". Push: seeded episodes (simulator episode seeds
``PUSH_EVAL_SEED0 + i``: box pose, goal, mass and friction fixed per seed),
distinct from the training seeds (drawn by the environments' generators).

Per episode: success and final distance (TCP to goal for reach, box to goal
for push) at the last step, ECV (fraction of policy steps whose joint velocity
targets violate a velocity, acceleration or jerk limit, Eq. 6.5) and NTE
(Eq. 6.6), both from the controller. Aggregates: SR in %, ACC in cm
(mean ± std of the final distance), ECV in %, NTE.
The policy acts deterministically (the mean of its Gaussian).
"""
from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from policy_node.action_delay import ActionDelay
from policy_node.envs import PandaEnv
from sim_bridge.simulation import REACH_GOAL_HIGH, REACH_GOAL_LOW

GRID_POINTS = 3
PUSH_EVAL_SEED0 = 900_000
REACH_EVAL_SEED0 = 800_000  # reach episodes with sampled goals (evaluate's reach_episodes): unseen in training
PUSH_EVAL_EPISODES = 30


def reach_goal_grid(points: int = GRID_POINTS) -> np.ndarray:
    """(points^3, 3) goals on a regular grid over the reach goal region (m, world)."""
    axes = [np.linspace(lo, hi, points) for lo, hi in zip(REACH_GOAL_LOW, REACH_GOAL_HIGH)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)


@dataclass
class EpisodeResult:
    success: bool
    final_distance: float  # m
    ecv: float
    nte: float
    episode_return: float


class DelayedPolicy:
    """``act`` with a policy-level latency of ``steps`` policy periods (:class:`~policy_node.action_delay.ActionDelay`):
    the action applied at step k is the one decided at step k - steps. One per episode."""

    def __init__(self, act: Callable[[np.ndarray], np.ndarray], steps: int) -> None:
        self.act, self.delay = act, ActionDelay(steps)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return self.delay(self.act(obs))


def run_episode(env: PandaEnv, act: Callable[[np.ndarray], np.ndarray], options: dict) -> EpisodeResult:
    """One episode with ``act(obs) -> action``."""
    obs, _ = env.reset(options=options)
    total = 0.0
    while True:
        obs, reward, terminated, truncated, info = env.step(act(obs))
        total += reward
        if terminated or truncated:
            return EpisodeResult(bool(info["is_success"]), float(info["distance"]), float(info["ecv"]),
                                 float(info["nte"]), total)


def summarize(results: list[EpisodeResult]) -> dict:
    d = np.array([r.final_distance for r in results]) * 100.0
    ecv = np.array([r.ecv for r in results]) * 100.0
    nte = np.array([r.nte for r in results])
    ret = np.array([r.episode_return for r in results])
    return {
        "episodes": len(results),
        "success_rate": 100.0 * float(np.mean([r.success for r in results])),
        "acc_cm_mean": float(np.mean(d)), "acc_cm_std": float(np.std(d)), "acc_cm_median": float(np.median(d)),
        "ecv_pct_mean": float(np.mean(ecv)), "ecv_pct_std": float(np.std(ecv)),
        "nte_mean": float(np.nanmean(nte)) if np.any(np.isfinite(nte)) else float("nan"),
        "return_mean": float(np.mean(ret)),
    }


def evaluate(model: Any, task: str, action_space: str, profile: str = "nominal", control_hz: int = 120,
             push_episodes: int = PUSH_EVAL_EPISODES, grid_points: int = GRID_POINTS,
             safety: bool = False, box_orientation: bool = False, progress: bool = True,
             controller_config: dict | None = None, robot_model: str = "panda",
             reach_episodes: int = 0, action_delay: int = 0) -> dict:
    """Evaluate an SB3 model (anything with ``predict``) and return figures plus episodes.

    ``reach_episodes``: reach only, this many episodes with goals the simulator samples
    (episode seeds ``REACH_EVAL_SEED0 + i``) after the goal grid. ``robot_model``: the arm the
    policy was trained for (its observation spec's).

    ``controller_config``: the settings the policy was trained with
    (:func:`policy_node.policy_store.controller_config`); None: the controller defaults.
    With ``safety`` the robot's torque-rate limit is on too, as deployed. ``action_delay``: policy periods
    between a decision and its action (:class:`DelayedPolicy`).
    """
    env = PandaEnv(task, action_space, control_hz=control_hz, profile=profile, seed=0, safety=safety,
                   box_orientation=box_orientation, controller_config=controller_config,
                   **({"robot_model": robot_model} if robot_model != "panda" else {}))
    act = lambda obs: model.predict(obs, deterministic=True)[0]  # noqa: E731
    if task == "reach":
        cases = [{"goal": g, "episode_seed": i} for i, g in enumerate(reach_goal_grid(grid_points))]
        cases += [{"episode_seed": REACH_EVAL_SEED0 + i} for i in range(reach_episodes)]
    else:
        cases = [{"episode_seed": PUSH_EVAL_SEED0 + i} for i in range(push_episodes)]
    results = [run_episode(env, DelayedPolicy(act, action_delay) if action_delay else act, c)
               for c in tqdm(cases, desc=f"eval {task}/{action_space}", disable=not progress, mininterval=5.0)]
    env.close()
    summary = summarize(results)
    summary.update(task=task, action_space=action_space, profile=profile, control_hz=control_hz, safety=safety,
                   action_delay=int(action_delay),
                   controller_config=dict(controller_config or {}))
    if robot_model != "panda":
        summary["robot_model"] = robot_model
    summary["per_episode"] = [
        {**({"goal": [round(float(x), 4) for x in c["goal"]]} if "goal" in c else {}),
         "episode_seed": int(c["episode_seed"]), "success": r.success,
         "final_distance_m": round(r.final_distance, 5), "ecv": round(r.ecv, 4),
         "nte": None if not np.isfinite(r.nte) else round(r.nte, 5)}
        for c, r in zip(cases, results)]
    return summary


def figures_line(s: dict) -> str:
    nte = "–" if not np.isfinite(s["nte_mean"]) else f"{s['nte_mean']:.4f}"
    return (f"| {s['action_space']} | {s['success_rate']:.0f} | {s['acc_cm_mean']:.2f} ± {s['acc_cm_std']:.2f} "
            f"| {s['acc_cm_median']:.2f} "
            f"| {s['ecv_pct_mean']:.0f} ± {s['ecv_pct_std']:.0f} | {nte} | {s['episodes']} |")


def markdown_table(summaries: list[dict], title: str) -> str:
    lines = [f"### {title}", "",
             "| space | SR [%] | ACC [cm] | ACC median [cm] | ECV [%] | NTE | episodes |", "|---|---|---|---|---|---|---|"]
    lines += [figures_line(s) for s in summaries]
    return "\n".join(lines) + "\n"


def json_safe(value: Any) -> Any:
    """NaN (NTE of JT) as null: strict JSON."""
    if isinstance(value, float) and not np.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, list):
        return [json_safe(v) for v in value]
    return value


def write_reports(summaries: list[dict], out_prefix: Path, title: str) -> None:
    """``<prefix>.json`` (everything) and ``<prefix>.md`` (the table)."""
    out_prefix = Path(out_prefix)
    out_prefix.parent.mkdir(parents=True, exist_ok=True)
    out_prefix.with_suffix(".json").write_text(json.dumps(json_safe(summaries), indent=1) + "\n")
    out_prefix.with_suffix(".md").write_text(markdown_table(summaries, title))
