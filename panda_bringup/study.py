"""The sim-to-real study (thesis Tables 6.2/6.3, Figures 6.6/6.7): ``bag_study``.

For every shipped policy of a task (``policy_node/policies/<task>/<space>``):

1. **SR sim**: the ROS-free evaluation in the ``nominal`` simulator, as the
   policy was trained (its control rate, no safety layer; the 27-goal grid for
   reach, seeded push episodes; :func:`policy_node.evaluation.evaluate`).
2. **The "real" runs**: ``--episodes`` episodes (seeds 0, 1, ...) through the
   full node graph on the ``gap`` robot: sim bridge, the 1 kHz lockstep
   controller with its safety layer (low-pass and rate limiter; the robot side
   limits the torque rate), the policy node; each recorded by bag_recorder into
   ``<out>/<task>_<space>_s<seed>/bag``.
3. From each bag (:mod:`bags.metrics`): success and ACC at the end, ECV and
   NTE as the controller published them, and OTE: the recorded actions replayed
   open loop through the same controller in the ``nominal`` simulator from the
   recorded start (Eq. 6.7), in rad and cm.

Writes ``<out>/<task>_study.md`` / ``.csv`` / ``.json`` and two plots:
``<task>_ote.png`` (OTE per action space) and ``<task>_nte_vs_sr.png`` (NTE
against the gap success rate, as Figures 6.6/6.7).
"""
from __future__ import annotations

import argparse
import csv
import json
import os
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from panda_common.paths import work_dir

if TYPE_CHECKING:
    from bags.metrics import EpisodeReport

ROOT = work_dir()
DEFAULT_OUT = ROOT / "bags" / "study"
EPISODE_STEPS = {"reach": 200, "push": 400}
POLICY_HZ = 60.0


@dataclass
class SpaceResult:
    task: str
    action_space: str
    policy_steps_trained: int
    sr_sim: float  # %
    acc_sim_cm: float
    episodes: int = 0
    sr_gap: float = float("nan")  # %
    acc_gap_cm: float = float("nan")
    ecv_pct: float = float("nan")
    nte: float = float("nan")
    ote_rad: float = float("nan")
    ote_cm: float = float("nan")
    bags: list[str] = field(default_factory=list)
    errors: list[str] = field(default_factory=list)


def shipped_spaces(task: str) -> list[str]:
    from controller_node.spaces import ACTION_SPACES
    from policy_node.policy_store import policy_dir
    return [s for s in ACTION_SPACES if (policy_dir(task, s) / "model.zip").is_file()]


def sim_success(task: str, space: str) -> tuple[float, float, int]:
    """(SR %, ACC cm, training steps) of the shipped policy in the nominal simulator as it was
    trained (control rate, safety layer), on as many push episodes as its manifest's evaluation."""
    from stable_baselines3 import PPO

    from policy_node.evaluation import evaluate
    from policy_node.policy_store import policy_dir, read_policy_info, trained_settings

    path = policy_dir(task, space) / "model.zip"
    info = read_policy_info(path)
    summary = evaluate(PPO.load(path, device="cpu"), task, space, profile="nominal", progress=False,
                       push_episodes=int(info.get("evaluation", {}).get("episodes", 30)), **trained_settings(info))
    return summary["success_rate"], summary["acc_cm_mean"], int(info["steps"])


def graph_episode(task: str, space: str, seed: int, sim_profile: str, run_dir: Path, timeout: float,
                  progress: bool, action_delay: int = 0) -> Path:
    """One recorded episode of the shipped policy through the graph; returns the bag. ``action_delay``:
    the policy node's policy-level latency in policy steps."""
    from policy_node.policy_store import policy_dir
    from panda_bringup.graph_episode import run_graph_episode
    from panda_bringup.graph_profiles import default_params_file, load_params

    params = load_params(default_params_file(task))
    params["policy"].update(policy_path=str(policy_dir(task, space) / "model.zip"), action_space=space,
                            action_delay=int(action_delay))
    params["controller"].update(action_space=space, safety_layer=True)
    if task == "push":
        params["policy"]["object_source"] = "tracker"
    bag = run_dir / "bag"
    run_graph_episode(task, params, run_dir, bag, seed, sim_profile, EPISODE_STEPS[task] / POLICY_HZ, timeout,
                      progress=progress, desc=f"{task}/{space} seed {seed}")
    return bag


def bag_metrics(bag: Path, run_dir: Path, task: str, space: str, seed: int) -> EpisodeReport:
    """bags.metrics of the episode: its report (success, ACC, ECV, NTE, OTE)."""
    from bags.metrics import evaluate_episode
    from bags.reader import BagReader
    from bags.metrics_cli import controller_config_of_run

    with BagReader(bag) as reader:
        episode = reader.episodes()[-1].first_steps(EPISODE_STEPS[task], POLICY_HZ)
        return evaluate_episode(episode, space, replay_profile="nominal", config=controller_config_of_run(run_dir / "log"),
                                task=task, seed=seed, bag=str(bag))


def run_study(task: str, spaces: list[str], episodes: int, sim_profile: str, out: Path, timeout: float,
              progress: bool = True, keep_going: bool = True, resume: bool = False,
              action_delay: int = 0) -> list[SpaceResult]:
    """``resume``: evaluate the bag of a run that finished before, on the same robot and delay, instead of
    running it again."""
    setting = f"{sim_profile}\n" if not action_delay else f"{sim_profile} action_delay {int(action_delay)}\n"
    out.mkdir(parents=True, exist_ok=True)
    results = []
    for space in spaces:
        sr, acc, steps = sim_success(task, space)
        result = SpaceResult(task, space, steps, sr, acc)
        reports = []
        for seed in range(episodes):
            run_dir = out / f"{task}_{space}_s{seed}"
            done = run_dir / "done"
            try:
                if not (resume and done.is_file() and done.read_text() == setting):
                    if run_dir.exists():
                        import shutil
                        shutil.rmtree(run_dir)
                    run_dir.mkdir(parents=True)
                    graph_episode(task, space, seed, sim_profile, run_dir, timeout, progress, action_delay)
                    done.write_text(setting)
                bag = run_dir / "bag"
                try:
                    reports.append(bag_metrics(bag, run_dir, task, space, seed))
                except Exception:
                    done.unlink()  # a bad recording (e.g. lost messages) is run again on --resume
                    raise
                result.bags.append(str(bag.relative_to(ROOT)) if bag.is_relative_to(ROOT) else str(bag))
            except Exception as e:  # noqa: BLE001 - one failed run is reported, the study goes on
                if not keep_going:
                    raise
                result.errors.append(f"seed {seed}: {e}")
        if reports:
            result.episodes = len(reports)
            result.sr_gap = 100.0 * float(np.mean([r.success for r in reports]))
            result.acc_gap_cm = float(np.mean([r.acc_cm for r in reports]))
            result.ecv_pct = 100.0 * float(np.mean([r.ecv for r in reports]))
            result.nte = float(np.nanmean([r.nte for r in reports])) if any(np.isfinite(r.nte) for r in reports) \
                else float("nan")
            result.ote_rad = float(np.mean([r.ote_rad for r in reports]))
            result.ote_cm = float(np.mean([r.ote_cm for r in reports]))
        results.append(result)
        print(row_text(result, sim_profile), flush=True)
    return results


def _f(value: float, fmt: str) -> str:
    return "–" if value is None or not np.isfinite(value) else format(value, fmt)


def row_text(r: SpaceResult, sim_profile: str = "gap") -> str:
    return (f"{r.action_space}: SR sim {_f(r.sr_sim, '.0f')} %, SR {r.episodes} {sim_profile} episodes "
            f"{_f(r.sr_gap, '.0f')} %, ACC {_f(r.acc_gap_cm, '.1f')} cm, ECV {_f(r.ecv_pct, '.1f')} %, "
            f"NTE {_f(r.nte, '.3f')}, OTE {_f(r.ote_rad, '.4f')} rad / {_f(r.ote_cm, '.2f')} cm"
            + (f"; errors: {'; '.join(r.errors)}" if r.errors else ""))


def markdown(results: list[SpaceResult], task: str, sim_profile: str, episodes: int, action_delay: int = 0) -> str:
    delay = (f", each action {action_delay} policy step(s) after its decision (policy `action_delay`)"
             if action_delay else "")
    lines = [f"# Sim-to-real study, {task} (Table 6.{2 if task == 'reach' else 3} of the thesis)", "",
             f"SR sim: ROS-free evaluation in `nominal` as trained. The rest: {episodes} episode(s) per space "
             f"through the node graph on `{sim_profile}` (1 kHz lockstep controller, safety layer on{delay}), recorded; "
             "OTE: the recorded actions replayed open loop in `nominal`.", "",
             f"| space | trained steps | SR sim [%] | SR {sim_profile} [%] | ACC {sim_profile} [cm] | ECV [%] | NTE | "
             "OTE [rad] | OTE [cm] |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in results:
        lines.append(f"| {r.action_space} | {r.policy_steps_trained // 1000} k | {_f(r.sr_sim, '.0f')} | "
                     f"{_f(r.sr_gap, '.0f')} | {_f(r.acc_gap_cm, '.1f')} | {_f(r.ecv_pct, '.1f')} | "
                     f"{_f(r.nte, '.3f')} | {_f(r.ote_rad, '.4f')} | {_f(r.ote_cm, '.2f')} |")
    errors = [f"- {r.action_space} {e}" for r in results for e in r.errors]
    if errors:
        lines += ["", "Runs that failed:", *errors]
    return "\n".join(lines) + "\n"


def plots(results: list[SpaceResult], task: str, out: Path) -> list[Path]:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    done = [r for r in results if r.episodes]
    paths = []
    fig, ax = plt.subplots(figsize=(9, 4))
    ax.bar([r.action_space for r in done], [r.ote_rad for r in done], color="tab:blue")
    ax.set(ylabel="OTE [rad]", title=f"{task}: offline trajectory error, gap recording replayed in nominal")
    ax.tick_params(axis="x", rotation=45)
    fig.tight_layout()
    paths.append(out / f"{task}_ote.png")
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(6, 4.5))
    for r in done:
        if np.isfinite(r.nte):
            ax.scatter(r.nte, r.sr_gap, color="tab:red")
            ax.annotate(r.action_space, (r.nte, r.sr_gap), textcoords="offset points", xytext=(4, 4), fontsize=8)
    ax.set(xlabel="NTE", ylabel="success rate on gap [%]", title=f"{task}: tracking error against transfer",
           ylim=(-5, 105))
    fig.tight_layout()
    paths.append(out / f"{task}_nte_vs_sr.png")
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)
    return paths


def write_reports(results: list[SpaceResult], task: str, sim_profile: str, episodes: int, out: Path,
                  action_delay: int = 0) -> list[Path]:
    written = [out / f"{task}_study.md", out / f"{task}_study.csv", out / f"{task}_study.json"]
    written[0].write_text(markdown(results, task, sim_profile, episodes, action_delay))
    with open(written[1], "w", newline="") as f:
        w = csv.writer(f)
        keys = [k for k in asdict(results[0]) if k not in ("bags", "errors")] if results else []
        w.writerow(keys)
        for r in results:
            w.writerow([asdict(r)[k] for k in keys])

    def clean(v: object) -> object:
        return None if isinstance(v, float) and not np.isfinite(v) else v
    written[2].write_text(json.dumps([{k: clean(v) for k, v in asdict(r).items()} for r in results], indent=1) + "\n")
    return written + plots(results, task, out)


def main(argv: list[str] | None = None) -> int:
    from controller_node.spaces import ACTION_SPACES

    p = argparse.ArgumentParser(prog="bag_study", description=__doc__.split("\n")[0])
    p.add_argument("--task", choices=("reach", "push"), default="reach")
    p.add_argument("--spaces", nargs="+", choices=ACTION_SPACES, default=None,
                   help="action spaces (default: every shipped policy of the task)")
    p.add_argument("--episodes", type=int, default=3, help="graph episodes per space (seeds 0, 1, ...)")
    p.add_argument("--sim-profile", choices=("gap", "gap_harsh", "nominal"), default="gap", help="the robot of the graph runs")
    p.add_argument("--action-delay", type=int, default=0,
                   help="policy steps between the policy's decision and its action (the policy node's action_delay)")
    p.add_argument("--out", type=Path, default=DEFAULT_OUT, help="bags, tables and plots go here")
    p.add_argument("--timeout", type=float, default=300.0, help="wall seconds per graph episode")
    p.add_argument("--resume", action="store_true", help="reuse the finished runs in --out instead of running them again")
    args = p.parse_args(sys.argv[1:] if argv is None else argv)
    if args.episodes < 1:
        p.error("--episodes must be >= 1")
    if args.action_delay < 0:
        p.error("--action-delay must be >= 0")
    os.environ.setdefault("MUJOCO_GL", "egl")
    spaces = args.spaces or shipped_spaces(args.task)
    missing = [s for s in spaces if s not in shipped_spaces(args.task)]
    if missing:
        p.error(f"no shipped {args.task} policy for {', '.join(missing)}")
    start = time.monotonic()
    results = run_study(args.task, spaces, args.episodes, args.sim_profile, args.out.resolve(), args.timeout,
                        resume=args.resume, action_delay=args.action_delay)
    for path in write_reports(results, args.task, args.sim_profile, args.episodes, args.out.resolve(),
                              args.action_delay):
        print(f"wrote {path}")
    print(f"study took {time.monotonic() - start:.0f} s")
    return 0 if all(r.episodes for r in results) else 1


if __name__ == "__main__":
    sys.exit(main())
