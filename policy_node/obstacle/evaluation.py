"""Deterministic evaluation of obstacle policies (or the RMP baseline alone) on held-out episodes.

Episodes are the simulator's seeds ``EVAL_SEED0 + i`` (training draws seeds from the env's
RNG, which practically never hits these). Per episode: success (goal held 0.5 s, no collision in
the episode), the step the hold completed, collision, near goal (ended within 7 cm without a
collision), return, length.

Latent ablations (issue #25: does the policy use the camera?), each on the same episodes:

- ``real``: the β-VAE's latent of each camera image, as deployed;
- ``zero``: z = 0 in every step (the camera is not rendered);
- ``shuffled``: episode i sees the latents that episode i + 1 (mod n) produced in the ``real`` pass,
  frame by frame (holding its last one): the latents' distribution is kept, their link to this
  episode's scene is cut;
- ``fresh``: an untrained encoder of the same architecture (seed 0).
"""
from __future__ import annotations

import json
from pathlib import Path
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from sim_bridge.obstacles import KINDS

if TYPE_CHECKING:
    from policy_node.obstacle.env import PandaObstacleEnv

EVAL_SEED0 = 1_000_000
LATENT_MODES = ("real", "zero", "shuffled", "fresh")


def run_episodes(env: PandaObstacleEnv, act: Callable[[np.ndarray], np.ndarray], n_episodes: int,
                 seed0: int = EVAL_SEED0,
                 latent_sources: list[Callable[[int], np.ndarray] | None] | None = None) -> dict:
    """``latent_sources[i]``: what replaces episode i's latents (None: the encoder's)."""
    episodes, latents = [], []
    for i in range(n_episodes):
        env.latent_source = None if latent_sources is None else latent_sources[i]
        obs, _ = env.reset(options={"episode_seed": seed0 + i})
        ret, done, length = 0.0, False, 0
        while not done:
            obs, r, terminated, truncated, info = env.step(act(obs))
            ret += r
            length += 1
            done = terminated or truncated
        latents.append(list(env.episode_latents))
        episodes.append({"seed": seed0 + i, "success": bool(info["is_success"]), "success_step": info["success_step"],
                         "collision": bool(info["collision"]), "near_goal": bool(info["near_goal"]),
                         "return": ret, "length": length, "final_distance": info["distance"]})
    env.latent_source = None
    rate = lambda key: 100.0 * float(np.mean([e[key] for e in episodes]))  # noqa: E731
    return {"episodes_n": n_episodes, "success_rate": rate("success"), "collision_rate": rate("collision"),
            "near_goal_rate": rate("near_goal"), "mean_return": float(np.mean([e["return"] for e in episodes])),
            "episodes": episodes, "_latents": latents}


def _donor(latents: list[np.ndarray]) -> Callable[[int], np.ndarray]:
    return lambda k: latents[min(k, len(latents) - 1)]


def evaluate_with_latents(make_env: Callable[[str | None], PandaObstacleEnv], act: Callable[[np.ndarray], np.ndarray],
                          n_episodes: int, modes: tuple[str, ...]) -> list[dict]:
    """One result per latent mode, in ``modes`` order; ``make_env(encoder_weights)`` builds the env
    (None: the run's own encoder)."""
    unknown = set(modes) - set(LATENT_MODES)
    if unknown or not modes:
        raise ValueError(f"latent modes must be some of {LATENT_MODES}, got {modes}")
    results: dict[str, dict] = {}
    env = make_env(None)
    try:
        for mode in ("real", "zero", "shuffled"):
            if mode not in modes and not (mode == "real" and "shuffled" in modes):
                continue
            if mode == "real":
                sources = None
            elif mode == "zero":
                sources = [lambda k: np.zeros(env.latent_dim)] * n_episodes
            else:
                donors = results["real"]["_latents"]
                sources = [_donor(donors[(i + 1) % n_episodes]) for i in range(n_episodes)]
            results[mode] = run_episodes(env, act, n_episodes, latent_sources=sources)
    finally:
        env.close()
    if "fresh" in modes:
        env = make_env("fresh")
        try:
            results["fresh"] = run_episodes(env, act, n_episodes)
        finally:
            env.close()
    out = []
    for mode in modes:
        result = {k: v for k, v in results[mode].items() if k != "_latents"}
        out.append({"latent": mode, **result})
    return out


def evaluate_baseline(n_episodes: int = 20, n_obstacles: int = 1, encoder_weights: str | None = None,
                      obstacle_layout: str = "centred", obstacle_shapes: tuple[str, ...] | None = None) -> dict:
    """The RMP goal attractor alone (a = 0): what residual learning starts from."""
    from policy_node.obstacle.env import PandaObstacleEnv
    env = PandaObstacleEnv(n_obstacles=n_obstacles, baseline=True, seed=0, encoder_weights=encoder_weights,
                           obstacle_layout=obstacle_layout, obstacle_shapes=obstacle_shapes)
    try:
        result = run_episodes(env, lambda obs: np.zeros(7), n_episodes)
    finally:
        env.close()
    result.pop("_latents")
    return {"name": "RMP baseline alone (a = 0)", "mode": "baseline", "n_obstacles": n_obstacles,
            "obstacle_layout": obstacle_layout, "obstacle_shapes": list(env.sim.obstacle_shapes), **result}


def _policy_settings(run_dir: Path, checkpoint: str) -> dict:
    """What an evaluation needs of a training run (train.json) or a shipped policy (manifest.json)."""
    if (run_dir / "train.json").is_file():
        record = json.loads((run_dir / "train.json").read_text())
        config = record["config"]
        return {"baseline": record["baseline"], "encoder": config.get("encoder_weights"),
                "controller": record.get("controller"), "mode": config["mode"], "seed": config["seed"],
                "layout": config.get("obstacle_layout", "centred"), "shapes": config.get("obstacle_shapes"),
                "steps": record["steps"], "policy": run_dir / checkpoint, "checkpoint": checkpoint}
    if (run_dir / "manifest.json").is_file():
        man = json.loads((run_dir / "manifest.json").read_text())
        return {"baseline": man["mode"] == "RPL", "encoder": str(run_dir / man["encoder"]["weights"]),
                "controller": man["controller"], "mode": man["mode"], "seed": man["training"]["config"]["seed"],
                "layout": man["training"]["config"].get("obstacle_layout", "centred"),
                "shapes": man["training"]["config"].get("obstacle_shapes"),
                "steps": man["training"].get("steps"), "policy": run_dir / man["policy"],
                "checkpoint": f"shipped ({man['checkpoint']})"}
    raise FileNotFoundError(f"{run_dir} holds neither a training run (train.json) nor a shipped policy (manifest.json)")


def evaluate_run(run_dir: Path, n_episodes: int = 20, n_obstacles: int = 1,
                 encoder_weights: str | None = None, checkpoint: str = "model.zip",
                 latents: tuple[str, ...] = ("real",), obstacle_layout: str | None = None,
                 obstacle_shapes: tuple[str, ...] | None = None) -> list[dict]:
    """The deterministic policy of a training run or a shipped policy folder on the held-out episodes,
    once per latent mode; on its training's obstacle layout and shapes unless ``obstacle_layout`` or
    ``obstacle_shapes`` say others (a run trained on two shapes, tested on the third)."""
    from policy_node.obstacle.env import PandaObstacleEnv
    from policy_node.obstacle.store import load_policy
    run_dir = Path(run_dir)
    settings = _policy_settings(run_dir, checkpoint)
    weights = encoder_weights or settings["encoder"]
    model = load_policy(settings["policy"])
    layout = obstacle_layout or settings["layout"]
    shapes = tuple(obstacle_shapes or settings["shapes"] or KINDS)

    def make_env(override: str | None):
        return PandaObstacleEnv(n_obstacles=n_obstacles, baseline=settings["baseline"], seed=0,
                                encoder_weights=override or weights, controller_config=settings["controller"],
                                obstacle_layout=layout, obstacle_shapes=shapes)

    results = evaluate_with_latents(make_env, lambda obs: model.predict(obs, deterministic=True)[0], n_episodes,
                                    tuple(latents))
    return [{"name": run_dir.name, "checkpoint": settings["checkpoint"], "mode": settings["mode"],
             "seed": settings["seed"], "steps": settings["steps"], "n_obstacles": n_obstacles,
             "obstacle_layout": layout, "obstacle_shapes": list(shapes),
             "training_shapes": list(settings["shapes"] or KINDS), **r} for r in results]
