"""How the scene camera sees the first obstacle's offset from the straight path: the image motion per metre
of each path-frame coordinate, and how much of each lies along the optical axis (seen only as a change of
distance, i.e. of apparent size).

For the held-out episodes of a layout (the probe's seeds), the first obstacle's centre is projected with
the camera model (:func:`sim_bridge.camera.camera_model`) and the pixel coordinates (u right, v down)
are fitted by least squares to its (along, side, up) coordinates in the path's frame
(:func:`sim_bridge.obstacles.path_frame`). No rendering: the figures are geometry.

    python -m policy_node.obstacle.camera_geometry --layout offset_large --episodes 400 \\
        --out policy_node/obstacle/results/camera_geometry
"""
from __future__ import annotations

import argparse
import json
import shlex
import sys
from pathlib import Path

import numpy as np

from policy_node.obstacle.probe import FIRST_SEED, TARGETS


def measure(layout: str, episodes: int) -> dict:
    """Per path-frame axis: its components along the image's right/down axes and the optical axis, and
    the fitted pixels per metre in u and v; the spread of each coordinate and of the camera distance."""
    from sim_bridge.camera import camera_model
    from sim_bridge.obstacles import path_coordinates, path_frame
    from sim_bridge.simulation import OBSTACLE_GOAL, PandaSim

    sim = PandaSim("obstacle", seed=0, n_obstacles=1, obstacle_layout=layout)
    coords, pixels, distance = [], [], []
    try:
        for k in range(episodes):
            sim.reset(seed=FIRST_SEED + k)
            start = sim.tcp_position()
            centre = np.asarray(sim.obstacles()[0]["position"], float)
            camera = camera_model(sim.model, sim.data)
            coords.append(path_coordinates(centre, start, OBSTACLE_GOAL))
            pixels.append(camera.project(centre)[0])
            distance.append(float(np.linalg.norm(centre - camera.position)))
        axes = dict(zip(TARGETS, path_frame(start, OBSTACLE_GOAL)))
    finally:
        sim.close()
    c, uv = np.array(coords), np.array(pixels)
    fit = np.linalg.lstsq(np.c_[c, np.ones(len(c))], uv, rcond=None)[0]  # (4, 2): px per m of each coordinate
    rotation = camera.rotation  # columns: image right, image down, optical axis (world)
    out = {"layout": layout, "episodes": episodes, "first_seed": FIRST_SEED, "image_size": [camera.width, camera.height],
           "camera_distance_m": {"mean": float(np.mean(distance)), "std": float(np.std(distance))}, "axes": {}}
    for j, name in enumerate(TARGETS):
        v = axes[name]
        out["axes"][name] = {
            "world": [float(x) for x in v], "std_cm": float(c[:, j].std() * 100),
            "image_right": float(v @ rotation[:, 0]), "image_down": float(v @ rotation[:, 1]),
            "optical_axis": float(v @ rotation[:, 2]),
            "px_per_m_u": float(fit[j, 0]), "px_per_m_v": float(fit[j, 1])}
    return out


def markdown(result: dict, command: str) -> str:
    lines = [f"# The scene camera and the obstacle's offset ({result['layout']}, {result['episodes']} episodes)", "",
             f"Regenerate: `{command}`", "",
             "| path axis | world direction | share on image right / image down / optical axis | image motion u, v "
             "(px per m, fitted) | spread (std, cm) |", "|---|---|---|---|---|"]
    for name, a in result["axes"].items():
        lines.append(f"| {name} | ({', '.join(f'{x:+.2f}' for x in a['world'])}) | {a['image_right']:+.2f} / "
                     f"{a['image_down']:+.2f} / {a['optical_axis']:+.2f} | {a['px_per_m_u']:+.0f}, "
                     f"{a['px_per_m_v']:+.0f} | {a['std_cm']:.1f} |")
    d = result["camera_distance_m"]
    lines += ["", f"Obstacle centre to camera: {d['mean']:.2f} ± {d['std']:.3f} m; image "
              f"{result['image_size'][0]}×{result['image_size'][1]} px.", ""]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="obstacle_camera_geometry", description=__doc__.split("\n\n")[0])
    p.add_argument("--layout", default="offset_large", help="obstacle layout (sim_bridge.obstacles.LAYOUTS)")
    p.add_argument("--episodes", type=int, default=400)
    p.add_argument("--out", type=Path, default=None, help="write OUT.json and OUT.md")
    a = p.parse_args(argv)
    if a.episodes < 2:
        p.error("--episodes must be at least 2")
    try:
        result = measure(a.layout, a.episodes)
    except ValueError as e:
        p.error(str(e))
    command = "python -m policy_node.obstacle.camera_geometry " + shlex.join(sys.argv[1:] if argv is None else argv)
    text = markdown(result, command)
    print(text)
    if a.out is not None:
        a.out.parent.mkdir(parents=True, exist_ok=True)
        a.out.with_suffix(".json").write_text(json.dumps({"command": command, **result}, indent=1) + "\n")
        a.out.with_suffix(".md").write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
