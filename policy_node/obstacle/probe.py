"""Does the beta-VAE's latent tell where the obstacle is? A linear probe on the first frame of each episode.

For each held-out episode of a layout, the first camera frame (the arm at the task's fixed start) is
encoded and the first obstacle's centre is expressed in the straight path's frame
(:func:`sim_bridge.obstacles.path_frame`): ``along`` the path, and the offset across it, ``side``
(horizontal) and ``up``. A ridge regression from the latent (16 + a constant) is fitted on the first half
of the episodes and scored on the second: R² per target, and for ``side`` and ``up`` how often the sign
of the prediction is right (which way a detour should go). The same with an untrained encoder of the same
architecture (:func:`policy_node.obstacle.latent.fresh_encoder`) says how much of that the training put
there, and the image's first 16 principal components (of 32×32 grey images, fitted on the fit half) how
much a 16-number summary of the pixels holds at all. A policy can only use what a probe of its latent finds, so a low R² is a bound on the camera's use;
a high one is not proof that a policy uses it (``obstacle_eval --latent`` measures that).

    python -m policy_node.obstacle.probe --layouts centred offset offset_large --episodes 400 \\
        --out policy_node/obstacle/results/latent_probe
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

TARGETS = ("along", "side", "up")
FIRST_SEED = 700_000  # far from training (0..) and evaluation seeds
RIDGE = 1e-2


def episodes(layout: str, n: int) -> tuple[np.ndarray, np.ndarray]:
    """First frames (n, 128, 128, 3) and the first obstacle's (along, side, up) in metres."""
    from sim_bridge.obstacles import path_coordinates
    from sim_bridge.simulation import OBSTACLE_GOAL, PandaSim

    sim = PandaSim("obstacle", seed=0, n_obstacles=1, obstacle_layout=layout)
    images, coords = [], []
    try:
        for k in range(n):
            sim.reset(seed=FIRST_SEED + k)
            start = sim.tcp_position()  # where the obstacles were sampled from: the arm has not moved
            coords.append(path_coordinates(sim.obstacles()[0]["position"], start, OBSTACLE_GOAL))
            images.append(sim.render(128, 128))
    finally:
        sim.close()
    return np.stack(images), np.array(coords)


def fit_score(z: np.ndarray, y: np.ndarray, ridge: float = RIDGE) -> dict[str, dict[str, float]]:
    """Ridge fit on the first half of (z, y), scored on the second: R² per target, sign accuracy of
    side and up. The latent is standardised with the fit half's statistics."""
    k = len(z) // 2
    mu, sd = z[:k].mean(0), z[:k].std(0) + 1e-8
    x = np.c_[(z - mu) / sd, np.ones(len(z))]
    reg = ridge * k * np.eye(x.shape[1])
    reg[-1, -1] = 0.0  # the constant is not shrunk
    w = np.linalg.solve(x[:k].T @ x[:k] + reg, x[:k].T @ y[:k])
    pred, truth = x[k:] @ w, y[k:]
    out = {}
    for j, name in enumerate(TARGETS):
        ss = float(np.sum((truth[:, j] - truth[:, j].mean()) ** 2))
        out[name] = {"r2": 1.0 - float(np.sum((pred[:, j] - truth[:, j]) ** 2)) / ss if ss > 0 else float("nan"),
                     "std_m": float(truth[:, j].std())}
        if name != "along":
            out[name]["sign_accuracy"] = float(np.mean(np.sign(pred[:, j]) == np.sign(truth[:, j])))
    return out


def pixel_components(images: np.ndarray, fit: int, k: int = 16) -> np.ndarray:
    """The first ``k`` principal components of 32×32 grey images, the basis fitted on the first ``fit``."""
    grey = images.astype(float).mean(-1)
    small = grey.reshape(len(images), 32, grey.shape[1] // 32, 32, grey.shape[2] // 32).mean((2, 4))
    flat = small.reshape(len(images), -1)
    centred = flat - flat[:fit].mean(0)
    _, _, vt = np.linalg.svd(centred[:fit], full_matrices=False)
    return centred @ vt[:k].T


def probe(layouts: list[str], n: int, encoder_weights: str | None = None) -> list[dict]:
    import torch

    from policy_node.obstacle.latent import fresh_encoder, load_encoder

    torch.set_num_threads(1)
    torch.set_flush_denormal(True)
    trained, info = load_encoder(encoder_weights)
    encoders = {"trained": trained, "untrained (fresh)": fresh_encoder(seed=0)}
    rows = []
    for layout in layouts:
        images, coords = episodes(layout, n)
        for name, encoder in encoders.items():
            z = np.asarray(encoder.encode(images)[0], float)
            rows.append({"layout": layout, "encoder": name, "episodes": n, "held_out": n - n // 2,
                         **fit_score(z, coords)})
        rows.append({"layout": layout, "encoder": "pixels (PCA 16)", "episodes": n, "held_out": n - n // 2,
                     **fit_score(pixel_components(images, n // 2), coords)})
        print(f"probe: {layout} done", file=sys.stderr)
    return rows


def markdown(rows: list[dict], command: str) -> str:
    lines = ["| layout | encoder | R² along | R² side | R² up | side sign right (%) | up sign right (%) "
             "| std side / up (cm) |", "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['layout']} | {r['encoder']} | {r['along']['r2']:.2f} | {r['side']['r2']:.2f} "
                     f"| {r['up']['r2']:.2f} | {100 * r['side']['sign_accuracy']:.0f} "
                     f"| {100 * r['up']['sign_accuracy']:.0f} "
                     f"| {100 * r['side']['std_m']:.1f} / {100 * r['up']['std_m']:.1f} |")
    n = rows[0]["episodes"] if rows else 0
    return ("Linear probe of the beta-VAE latent (first frame of each episode) for the first obstacle's position "
            f"in the path's frame; ridge fitted on {n // 2} episodes, scored on the other {n - n // 2} "
            f"(`policy_node/obstacle/probe.py`).\n\n" + "\n".join(lines) + f"\n\nCommand: `{command}`\n")


def main(argv: list[str] | None = None) -> int:
    from sim_bridge.obstacles import LAYOUTS

    p = argparse.ArgumentParser(prog="python -m policy_node.obstacle.probe", description=__doc__.split("\n")[0])
    p.add_argument("--layouts", nargs="+", choices=LAYOUTS, default=list(LAYOUTS))
    p.add_argument("--episodes", type=int, default=400, help="episodes per layout (half fit, half scored)")
    p.add_argument("--encoder", default=None, help="beta-VAE weights (default: the shipped encoder)")
    p.add_argument("--out", type=Path, required=True, help="writes <out>.json and <out>.md")
    args = p.parse_args(argv)
    if args.episodes < 20:
        p.error("--episodes must be at least 20")
    rows = probe(args.layouts, args.episodes, args.encoder)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.with_suffix(".json").write_text(json.dumps(rows, indent=2) + "\n")
    command = "python -m policy_node.obstacle.probe " + " ".join(argv if argv is not None else sys.argv[1:])
    args.out.with_suffix(".md").write_text(markdown(rows, command))
    print(markdown(rows, command))
    return 0


if __name__ == "__main__":
    sys.exit(main())
