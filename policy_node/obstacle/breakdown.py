"""Where do the chapter-7 policies fail? Evaluation outcomes by the first obstacle's offset and kind.

Every held-out episode of an ``obstacle_eval`` / ``obstacle_study`` evaluation is re-drawn from its seed
(the obstacles only: ``PandaSim.reset`` of the run's layout, the arm at its start) and the first
obstacle's centre expressed across the straight path (:func:`sim_bridge.obstacles.path_coordinates`:
``side``, horizontal, and ``up``). The episodes are then grouped by the direction of that offset — the
obstacle below the path (the short detour goes over it), above it, or to either side — and by its kind,
per run and pooled over the runs of a mode (with the real latent; every run is evaluated on the same
seeds, so pooling counts each seed once per run). A policy that reads the obstacle's place from the camera
succeeds about as often in every direction; one that learned a single detour succeeds where that detour
is the short way round.

    python -m policy_node.obstacle.breakdown policy_node/obstacle/results/offset_large/eval.json \\
        --out policy_node/obstacle/results/offset_large/breakdown
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

# Direction of the first obstacle's offset from the path, atan2(up, side) in degrees: quadrants about the axes.
SECTORS = (("below", -135.0, -45.0), ("side +", -45.0, 45.0), ("above", 45.0, 135.0))
OTHER_SECTOR = "side −"


def sector(side: float, up: float) -> str:
    """The quadrant of the offset (side, up): below, side +, above or side − (the rest)."""
    angle = float(np.degrees(np.arctan2(up, side)))
    return next((name for name, lo, hi in SECTORS if lo <= angle < hi), OTHER_SECTOR)


def episode_geometry(seeds: list[int], layout: str, n_obstacles: int = 1,
                     shapes: tuple[str, ...] | None = None) -> dict[int, dict]:
    """Per seed: the first obstacle's kind, (along, side, up) offset from the start TCP and its sector."""
    from sim_bridge.obstacles import KINDS, path_coordinates
    from sim_bridge.simulation import OBSTACLE_GOAL, PandaSim

    sim = PandaSim("obstacle", seed=0, n_obstacles=n_obstacles, obstacle_layout=layout,
                   obstacle_shapes=tuple(shapes or KINDS))
    out = {}
    try:
        for seed in seeds:
            sim.reset(seed=seed)
            first = sim.obstacles()[0]
            along, side, up = path_coordinates(first["position"], sim.tcp_position(), OBSTACLE_GOAL)
            out[seed] = {"kind": first["kind"], "along": along, "side": side, "up": up, "sector": sector(side, up)}
    finally:
        sim.close()
    return out


def _rates(episodes: list[dict]) -> dict:
    n = len(episodes)
    return {"episodes": n,
            "success": 100.0 * float(np.mean([e["success"] for e in episodes])) if n else float("nan"),
            "collision": 100.0 * float(np.mean([e["collision"] for e in episodes])) if n else float("nan")}


def breakdown(evals: list[dict], geometry: dict[int, dict]) -> list[dict]:
    """Rows of (group, scope, key) -> episodes, success %, collision %: per run and pooled per (mode,
    obstacles), by sector and by kind, with the real latent only."""
    runs = [e for e in evals if e.get("mode") != "baseline" and e.get("latent", "real") == "real"]
    scopes: dict[str, list[dict]] = {}
    for e in runs:
        scopes[e["name"]] = e["episodes"]
        scopes.setdefault(f"{e['mode']}, {e.get('n_obstacles', 1)} obstacle(s), all runs", []).extend(e["episodes"])
    rows = []
    for scope, episodes in scopes.items():
        for group, keys in (("sector", [s for s, _, _ in SECTORS] + [OTHER_SECTOR]),
                            ("kind", sorted({geometry[e["seed"]]["kind"] for e in episodes}))):
            for key in keys:
                chosen = [e for e in episodes if geometry[e["seed"]][group] == key]
                rows.append({"scope": scope, "group": group, "key": key, **_rates(chosen)})
    return rows


def markdown(rows: list[dict], command: str) -> str:
    lines = ["| runs | by | first obstacle | episodes | success (%) | collisions (%) |", "|---|---|---|---|---|---|"]
    for r in rows:
        fmt = lambda v: "-" if not np.isfinite(v) else f"{v:.0f}"  # noqa: E731
        lines.append(f"| {r['scope']} | {r['group']} | {r['key']} | {r['episodes']} | {fmt(r['success'])} "
                     f"| {fmt(r['collision'])} |")
    return ("Evaluation outcomes by where the first obstacle sits across the straight path (sector of its offset: "
            "below = the short detour goes over it) and by its kind; real latents "
            "(`policy_node/obstacle/breakdown.py`).\n\n" + "\n".join(lines) + f"\n\nCommand: `{command}`\n")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m policy_node.obstacle.breakdown", description=__doc__.split("\n")[0])
    p.add_argument("eval_json", type=Path, help="an obstacle_eval / obstacle_study eval.json")
    p.add_argument("--out", type=Path, required=True, help="writes <out>.json and <out>.md")
    args = p.parse_args(argv)
    evals = json.loads(args.eval_json.read_text())
    runs = [e for e in evals if e.get("mode") != "baseline"]
    settings = {(e.get("obstacle_layout", "centred"), int(e.get("n_obstacles", 1)), tuple(e.get("obstacle_shapes") or ()))
                for e in runs}
    if len(settings) != 1:
        p.error(f"the evaluations mix layouts, obstacle counts or shapes: {sorted(settings)}")
    (layout, n_obstacles, shapes), = settings
    seeds = sorted({ep["seed"] for e in runs for ep in e["episodes"]})
    geometry = episode_geometry(seeds, layout, n_obstacles, shapes or None)
    rows = breakdown(evals, geometry)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.with_suffix(".json").write_text(json.dumps({"layout": layout, "n_obstacles": n_obstacles,
                                                         "rows": rows, "geometry": geometry}, indent=1) + "\n")
    command = "python -m policy_node.obstacle.breakdown " + " ".join(argv if argv is not None else sys.argv[1:])
    args.out.with_suffix(".md").write_text(markdown(rows, command))
    print(markdown(rows, command))
    return 0


if __name__ == "__main__":
    sys.exit(main())
