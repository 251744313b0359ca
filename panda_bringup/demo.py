"""The main job (``./run.sh demo``): the push graph on the ``gap`` robot, recorded and evaluated.

Runs the push profile (THOR in the loop) with the 1 kHz controller and its safety layer on
the ``gap`` robot (lockstep by default, ``--mode realtime`` for the wall-clock loop) for one episode, records it with bag_recorder, computes SR, ACC, ECV, NTE and OTE
from the bag (bags.metrics: the actions replayed open loop in the nominal sim) and the loop timing,
prints a summary and writes a PNG of the end-effector and box paths and of the recorded against
the replayed joint trajectories.

Exit status: 0 for an evaluated episode (success or miss), 3 when the bridge reported a physics
fault (``sim_unstable``: the episode is a fault, neither a success nor a miss), 1 when the graph or
the recording failed.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING
from panda_bringup.study import EPISODE_STEPS, POLICY_HZ
from panda_common.paths import work_dir

if TYPE_CHECKING:
    import numpy as np

    from bags.reader import Episode, Positions

ROOT = work_dir()

EPISODE_S = EPISODE_STEPS["push"] / POLICY_HZ  # the push episode of training: 400 policy steps at 60 Hz


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="graph_demo", description=__doc__.split("\n")[0])
    p.add_argument("--seed", type=int, default=0, help="push episode seed (box pose, mass, friction, goal)")
    p.add_argument("--policy", type=Path, default=None, help="model.zip (default: the shipped push JV policy)")
    p.add_argument("--out", type=Path, default=ROOT / "runs" / "demo", help="bag, logs, summary and PNG go here")
    p.add_argument("--episode", type=float, default=EPISODE_S, help="s of simulated time after the first action")
    p.add_argument("--timeout", type=float, default=600.0, help="wall seconds before giving up")
    p.add_argument("--mode", choices=("lockstep", "realtime"), default="lockstep",
                   help="lockstep: one physics step per torque command (deterministic); realtime: the bridge "
                        "steps every 1 ms of wall time, as the robot does")
    p.add_argument("--record-camera", action="store_true",
                   help="also record /camera/image_raw (30 Hz rgb8, ~1.5 MB per s of sim time) and count its frames")
    return p


def _run_graph(args: argparse.Namespace, out: Path, bag: Path) -> None:
    from panda_bringup.graph_episode import run_graph_episode
    from panda_bringup.graph_profiles import default_params_file, load_params

    params = load_params(default_params_file("push"))
    params["controller"]["safety_layer"] = True
    if args.policy is not None:
        params["policy"]["policy_path"] = str(args.policy.resolve())
    if args.record_camera:
        from bags.recorder_config import DEFAULT_TOPICS
        from panda_common import topics
        params.setdefault("bag_recorder", {})["topics"] = [*DEFAULT_TOPICS, topics.CAMERA_IMAGE.name]
    run_graph_episode("push", params, out, bag, args.seed, "gap", args.episode, args.timeout, desc="push episode",
                      mode=args.mode)


def evaluate(bag: Path, seed: int, out: Path, episode_s: float = EPISODE_S) -> dict:
    """bags.metrics on the recorded episode (its first ``episode_s`` of sim time from the first
    action), loop timing, and the PNG."""
    import numpy as np

    from bags.metrics import evaluate_episode, replay_open_loop
    from bags.metrics_cli import controller_config_of_run
    from bags.reader import BagReader
    from panda_common import topics
    from panda_common.messages import stamp_s

    config = controller_config_of_run(out / "log")
    with BagReader(bag) as reader:
        # One episode (the bag holds no reset event), cut where training ends one: episode_s after the first action.
        episode = reader.episodes()[0].first_steps(round(episode_s * POLICY_HZ), POLICY_HZ)
        safety = bool(episode.controller.safety_layer_enabled[0])
        # One replay serves both the OTE and the plot.
        q_replay = replay_open_loop(episode, "JV", "push", seed, "nominal", 1 / 60, safety, config)
        report = evaluate_episode(episode, "JV", replay_profile="nominal", config=config, task="push", seed=seed,
                                  bag=str(bag), q_sim=q_replay)
        # The loop's figures over the episode (from its first action): before it the graph may wait
        # for the policy to come up (the push profile's policy barrier), which is start-up, not the loop.
        t0, t1 = float(episode.actions.t[0]), float(episode.joint_states.t[-1])
        loop = [(m.loop_period, m.compute_time) for _, m in reader.messages(topics.CONTROLLER_STATE.name)
                if t0 <= stamp_s(m.header.stamp) <= t1]
        statuses = [m for _, m in reader.messages(topics.BRIDGE_STATUS.name) if t0 <= stamp_s(m.header.stamp) <= t1]
        js = episode.joint_states.select(episode.joint_states.t >= t0)
        tracked = (reader.positions(topics.OBJECT_POSITION.name)
                   if topics.OBJECT_POSITION.name in reader.topics else None)
    period, compute = np.array(loop).T
    wall = js.bag_t[-1] - js.bag_t[0]
    timing = {"real_time_factor": float((js.t[-1] - js.t[0]) / wall) if wall > 0 else None,
              "controller_period_ms_p50": float(np.median(period) * 1e3),
              "controller_period_ms_p99": float(np.percentile(period, 99) * 1e3),
              "controller_compute_ms_p50": float(np.median(compute) * 1e3),
              "controller_compute_ms_p99": float(np.percentile(compute, 99) * 1e3)}
    if len(statuses) >= 2:
        # The bridge's own counters over the recorded stretch: steps run, late or skipped, and
        # steps on a stale command (realtime: no fresh command since the step before).
        first, last = statuses[0], statuses[-1]
        steps = max(int(last.steps - first.steps), 1)
        timing.update(mode=last.mode, bridge_steps=steps,
                      late_pct=100.0 * (last.steps_missed - first.steps_missed) / steps,
                      stale_pct=100.0 * (last.commands_late - first.commands_late) / steps)
    png = out / "demo.png"
    _plot(episode, q_replay, png, tracked)
    actions = episode.actions.t
    return {"bag": str(bag), "seed": seed, "success": report.success, "acc_cm": report.acc_cm,
            "ecv_pct": 100 * report.ecv, "nte": report.nte, "ote_rad": report.ote_rad, "ote_cm": report.ote_cm,
            "policy_steps": report.policy_steps, "timing": timing, "notes": report.notes, "plot": str(png),
            "box_lost": report.box_lost, "fault": report.fault,
            "tracker_error_cm": tracker_error_cm(tracked, episode.box, actions[0], actions[-1])}


def tracker_error_cm(tracked: Positions | None, box: Positions | None, t0: float, t1: float) -> dict | None:
    """THOR's box estimates against the true box (both ``bags.reader.Positions``) on the table plane,
    over [t0, t1] of sim time: median and 95th percentile in cm, and how many estimates; None
    without any."""
    import numpy as np

    if tracked is None or box is None or not len(box):
        return None
    tracked = tracked.select((tracked.t >= t0) & (tracked.t <= t1))
    if not len(tracked):
        return None
    i = np.clip(np.searchsorted(box.t, tracked.t), 1, len(box.t) - 1)
    i -= (tracked.t - box.t[i - 1]) < (box.t[i] - tracked.t)  # the nearer of the two neighbours
    error = 100.0 * np.hypot(*(tracked.xyz[:, :2] - box.xyz[i, :2]).T)
    return {"median": float(np.median(error)), "p95": float(np.percentile(error, 95)), "estimates": int(len(error))}


def _plot(episode: Episode, q_replay: np.ndarray, png: Path, tracked: Positions | None) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    js = episode.joint_states
    fig, axes = plt.subplots(1, 2, figsize=(13, 5))
    ax = axes[0]
    if episode.ee is not None and len(episode.ee):
        ax.plot(episode.ee.xyz[:, 0], episode.ee.xyz[:, 1], label="end effector")
    if episode.box is not None and len(episode.box):
        ax.plot(episode.box.xyz[:, 0], episode.box.xyz[:, 1], label="box")
        ax.plot(*episode.box.xyz[0, :2], "ks", label="box start")
    if tracked is not None and len(tracked):
        ax.plot(tracked.xyz[:, 0], tracked.xyz[:, 1], ".", color="0.5", markersize=2, label="box, THOR's estimate")
    if episode.goal is not None:
        ax.plot(episode.goal[0], episode.goal[1], "r*", markersize=14, label="goal")
    ax.set(xlabel="x [m]", ylabel="y [m]", title="paths on the table (top view)")
    ax.axis("equal")
    ax.legend()
    ax = axes[1]
    t = js.t - js.t[0]
    k = np.clip(np.round(t / 1e-3).astype(int), 0, len(q_replay) - 1)
    for j in range(7):
        line, = ax.plot(t, js.q[:, j], lw=1.2, label=f"q{j + 1}")
        ax.plot(t, q_replay[k, j], "--", lw=1.0, color=line.get_color())
    ax.set(xlabel="t [s]", ylabel="joint position [rad]",
           title="recorded on gap (solid) vs actions replayed in nominal (dashed)")
    ax.legend(ncol=4, fontsize=8)
    fig.tight_layout()
    fig.savefig(png, dpi=110)
    plt.close(fig)


def summary_text(r: dict) -> str:
    t = r["timing"]
    rtf = "n/a" if t["real_time_factor"] is None else f"{t['real_time_factor']:.2f}"
    # A flung box's final distance (metres to kilometres) says nothing about the push.
    acc = "ACC -- (box lost, see the note)" if r.get("box_lost") else f"ACC {r['acc_cm']:.2f} cm"
    outcome = "FAULT (physics)" if r.get("fault") else f"SR {100 * r['success']:.0f} %"
    return "\n".join([
        f"push on gap, seed {r['seed']}, safety layer on, {r['policy_steps']} policy steps",
        *([f"  the episode ended in a physics fault: {r['fault']}"] if r.get("fault") else []),
        f"  {outcome}   {acc}   ECV {r['ecv_pct']:.1f} %   "
        f"NTE {r['nte']:.4f}   OTE {r['ote_rad']:.4f} rad / {r['ote_cm']:.2f} cm",
        f"  loop: real-time factor {rtf} ({t.get('mode', 'lockstep')}), controller period p50 "
        f"{t['controller_period_ms_p50']:.2f} ms p99 {t['controller_period_ms_p99']:.2f} ms (wall), compute p50 "
        f"{t['controller_compute_ms_p50']:.2f} ms p99 {t['controller_compute_ms_p99']:.2f} ms",
    ] + ([] if t.get("mode") != "realtime" else [
        f"  bridge: {t['bridge_steps']} steps, {t['late_pct']:.2f} % late or skipped, {t['stale_pct']:.2f} % "
        f"on a stale command"]) + ([] if not r.get("tracker_error_cm") else [
        f"  THOR vs the true box: median {r['tracker_error_cm']['median']:.1f} cm, "
        f"p95 {r['tracker_error_cm']['p95']:.1f} cm ({r['tracker_error_cm']['estimates']} estimates)"]) + [
        f"  bag {r['bag']}", f"  plot {r['plot']}"] + [f"  note: {n}" for n in r["notes"]])


ATTEMPTS = 2  # a recording that lost messages is run once more (docs/testing.md: the recorder under CPU load)


def main(argv: list[str] | None = None) -> int:
    from bags.reader import TruncatedBagError

    args = parser().parse_args(sys.argv[1:] if argv is None else argv)
    os.environ.setdefault("MUJOCO_GL", "egl")  # the sim renders headless; the nodes inherit this
    for attempt in range(1, ATTEMPTS + 1):
        out = args.out.resolve() / time.strftime("%Y%m%d_%H%M%S")
        out.mkdir(parents=True, exist_ok=True)
        bag = out / "bag"
        try:
            _run_graph(args, out, bag)
            print("evaluating the bag (replaying the actions in the nominal sim) ...", flush=True)
            result = evaluate(bag, args.seed, out, args.episode)
            break
        except TruncatedBagError as e:
            # The bag is kept and the reason printed: the recorder dropped best-effort messages.
            print(f"graph_demo: {e}", file=sys.stderr)
            if attempt == ATTEMPTS:
                return 1
            print(f"graph_demo: the recording is incomplete; running the episode again "
                  f"({attempt + 1} of {ATTEMPTS})", file=sys.stderr)
        except (RuntimeError, ValueError, FileNotFoundError) as e:
            print(f"graph_demo: {e}", file=sys.stderr)
            return 1
    (out / "summary.json").write_text(json.dumps(result, indent=2) + "\n")
    print(summary_text(result))
    return 3 if result.get("fault") else 0


if __name__ == "__main__":
    sys.exit(main())
