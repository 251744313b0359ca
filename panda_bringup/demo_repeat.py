"""The main job's repeatability: ``graph_demo --seed k`` for many seeds, one table.

Runs the demo once per seed (each in its own output folder, one after another), then reads every
run's ``summary.json`` and its bag: success, ACC, ECV, the physics-fault and lost-box reports, the
box's largest speed (finite differences of /sim/ground_truth/object_pose, which the bag records at
the bridge's ground-truth rate) and the largest gap between consecutive /joint_states stamps, and
the real-time factor, and how many of the seed's recordings were incomplete (graph_demo runs an
episode again when its bag lost messages, so a lost message shows here, not in the gap); with ``-- --record-camera``, the camera frames recorded and their largest
stamp gap (30 Hz of sim time: 33–34 ms without a lost frame). ``--collect`` only reads folders an earlier call (or ``graph_demo --out``)
wrote. Writes ``<name>.json``, ``.csv`` and ``.md`` with per-seed rows and mean ± std.
"""
from __future__ import annotations

import argparse
import csv
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

FIELDS = ("seed", "exit", "success", "fault", "box_lost", "acc_cm", "ecv_pct", "box_max_speed_m_s",
          "joint_states", "joint_state_max_gap_ms", "incomplete_recordings", "camera_frames", "camera_max_gap_ms", "real_time_factor",
          "wall_s", "load_start", "load_end")


def _load() -> float:
    return os.getloadavg()[0]


def run_seed(seed: int, out: Path, extra: list[str]) -> dict:
    """One demo run into ``out``; its exit status, wall time and the load average around it."""
    from panda_common.paths import executable

    out.mkdir(parents=True, exist_ok=True)
    start, load_start = time.monotonic(), _load()
    with open(out / "demo.log", "w") as log:
        code = subprocess.call([str(executable("graph_demo")), "--seed", str(seed), "--out", str(out), *extra],
                               stdout=log, stderr=subprocess.STDOUT)
    run = {"seed": seed, "exit": code, "wall_s": time.monotonic() - start, "load_start": load_start,
           "load_end": _load()}
    (out / "repeat_run.json").write_text(json.dumps(run))
    return run


def read_run(out: Path) -> dict:
    """The row of one seed's folder: its summary and what its bag shows."""
    from bags.completeness import stamp_gaps
    from bags.reader import BagReader

    run = json.loads((out / "repeat_run.json").read_text()) if (out / "repeat_run.json").is_file() else {}
    log = out / "demo.log"
    if log.is_file():  # graph_demo runs an episode again when its recording lost messages; count those
        run["incomplete_recordings"] = log.read_text(errors="replace").count("the recording is incomplete")
    summaries = sorted(out.glob("*/summary.json"))
    if not summaries:  # the graph or the recording failed: no summary, the exit status says so
        return {**{k: None for k in FIELDS}, **run}
    s = json.loads(summaries[-1].read_text())
    row = {**{k: None for k in FIELDS}, **run, "seed": s["seed"], "success": bool(s["success"]),
           "fault": s.get("fault"), "box_lost": bool(s.get("box_lost")), "acc_cm": s["acc_cm"],
           "ecv_pct": s["ecv_pct"], "real_time_factor": s["timing"].get("real_time_factor")}
    with BagReader(s["bag"]) as reader:
        episode = reader.episodes()[-1]
    stamps, gap = stamp_gaps(episode.joint_states.t)
    row["joint_states"] = int(len(stamps))
    row["joint_state_max_gap_ms"] = None if gap is None else gap * 1e3
    frames = _camera_stamps(Path(s["bag"]), stamps[0], stamps[-1]) if len(stamps) else None
    if frames is not None:
        frames, frame_gap = stamp_gaps(frames)
        row["camera_frames"] = int(len(frames))
        row["camera_max_gap_ms"] = None if frame_gap is None else frame_gap * 1e3
    box = episode.box
    if box is not None and len(box) > 1:
        t, keep = np.unique(box.t, return_index=True)
        v = np.linalg.norm(np.diff(box.xyz[keep], axis=0), axis=1) / np.diff(t)
        row["box_max_speed_m_s"] = float(v.max())
    return row


def _camera_stamps(bag: Path, t0: float, t1: float) -> np.ndarray | None:
    """Unique stamps (s) of the recorded camera images within [t0, t1]; None if none were recorded."""
    from rosbags.highlevel import AnyReader

    from bags.typestore import typestore
    from panda_common import topics

    with AnyReader([bag], default_typestore=typestore()) as reader:
        connections = [c for c in reader.connections if c.topic == topics.CAMERA_IMAGE.name]
        if not connections:
            return None
        stamps = []
        for connection, _, raw in reader.messages(connections=connections):
            header = reader.deserialize(raw, connection.msgtype).header.stamp
            stamps.append(header.sec + header.nanosec * 1e-9)
    stamps = np.unique(np.array(stamps))
    return stamps[(stamps >= t0) & (stamps <= t1)]


def summarise(rows: list[dict]) -> dict:
    def stat(key: str) -> dict | None:
        v = np.array([r[key] for r in rows if r.get(key) is not None], dtype=float)
        return {"mean": float(v.mean()), "std": float(v.std(ddof=1)) if len(v) > 1 else 0.0,
                "max": float(v.max()), "n": int(len(v))} if len(v) else None

    evaluated = [r for r in rows if r.get("success") is not None]
    return {"runs": len(rows), "evaluated": len(evaluated),
            "successes": sum(bool(r["success"]) and not r.get("fault") for r in evaluated),
            "faults": sum(bool(r.get("fault")) for r in evaluated), "boxes_lost": sum(bool(r.get("box_lost")) for r in evaluated),
            "incomplete_recordings": sum(int(r.get("incomplete_recordings") or 0) for r in rows),
            "failed_runs": [r["seed"] for r in rows if r.get("success") is None],
            **{k: stat(k) for k in ("acc_cm", "ecv_pct", "box_max_speed_m_s", "joint_state_max_gap_ms",
                                    "camera_max_gap_ms", "real_time_factor", "wall_s", "load_start", "load_end")}}


def markdown(rows: list[dict], summary: dict, title: str) -> str:
    def f(v: object, digits: int = 2) -> str:
        if v is None:
            return "–"
        if isinstance(v, bool):
            return "yes" if v else "no"
        return f"{v:.{digits}f}" if isinstance(v, float) else str(v)

    def ms(key: str, digits: int = 2) -> str:
        s = summary[key]
        return "–" if s is None else f"{s['mean']:.{digits}f} ± {s['std']:.{digits}f} (max {s['max']:.{digits}f})"

    lines = [f"# {title}", "",
             f"{summary['runs']} runs, {summary['evaluated']} evaluated: {summary['successes']} successes, "
             f"{summary['faults']} physics faults, {summary['boxes_lost']} boxes lost, "
             f"{summary['incomplete_recordings']} incomplete recordings run again"
             + (f", no summary for seeds {summary['failed_runs']}" if summary["failed_runs"] else "") + ".", "",
             "| | mean ± std (max) |", "|---|---|",
             f"| ACC [cm] | {ms('acc_cm')} |", f"| ECV [%] | {ms('ecv_pct', 1)} |",
             f"| box's largest speed [m/s] | {ms('box_max_speed_m_s')} |",
             f"| largest /joint_states gap [ms] | {ms('joint_state_max_gap_ms')} |",
             f"| largest camera stamp gap [ms] (recorded only with --record-camera) | {ms('camera_max_gap_ms')} |",
             f"| real-time factor | {ms('real_time_factor')} |",
             f"| load average (1 min) at start / end | {ms('load_start', 1)} / {ms('load_end', 1)} |", "",
             "| " + " | ".join(FIELDS) + " |", "|" + "---|" * len(FIELDS)]
    lines += ["| " + " | ".join(f(r.get(k)) for k in FIELDS) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def parse_seeds(text: list[str]) -> list[int]:
    """``0 1 2`` or ``0-19``."""
    seeds: list[int] = []
    for item in text:
        lo, _, hi = item.partition("-")
        seeds += list(range(int(lo), int(hi) + 1)) if hi else [int(lo)]
    return seeds


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="demo_repeat", description=__doc__.split("\n")[0])
    p.add_argument("--seeds", nargs="+", default=["0-19"], help="seeds, e.g. 0-19 or 0 3 7")
    p.add_argument("--out", type=Path, required=True, help="one folder per seed (seed_<k>) and the tables")
    p.add_argument("--name", default="demo_repeat", help="file name of the tables")
    p.add_argument("--title", default="graph_demo repeatability", help="heading of the markdown table")
    p.add_argument("--collect", action="store_true", help="only read the seeds' folders, run nothing")
    p.add_argument("demo_args", nargs=argparse.REMAINDER, help="after --: passed to graph_demo")
    args = p.parse_args(argv)
    extra = [a for a in args.demo_args if a != "--"]
    seeds = parse_seeds(args.seeds)
    rows = []
    for seed in seeds:
        folder = args.out / f"seed_{seed}"
        if not args.collect:
            run = run_seed(seed, folder, extra)
            print(f"seed {seed}: exit {run['exit']}, {run['wall_s']:.0f} s", flush=True)
        rows.append(read_run(folder))
    summary = summarise(rows)
    (args.out / f"{args.name}.json").write_text(json.dumps({"summary": summary, "runs": rows}, indent=1))
    with open(args.out / f"{args.name}.csv", "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=FIELDS, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(rows)
    text = markdown(rows, summary, args.title)
    (args.out / f"{args.name}.md").write_text(text)
    print(text)
    return 0 if not summary["failed_runs"] else 1


if __name__ == "__main__":
    sys.exit(main())
