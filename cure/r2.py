"""Experiment R2 (Fig. 5.3's direction): sac_ae against sac_ae+CuRe during RL, evaluation curves over seeds.

    cure_r2 --task reacher_easy --seeds 0 1 2 --preset reduced --steps 100000 --eval-every 2000 \
        --cpus-per-run 0.33 --runs runs/cure/r2 --out cure/results/fig5_3

trains, per seed, a sac_ae run and a CuRe run (p_c = 0.2, the thesis's), each one cure.train command and
one run of the sweep runner on Ray (resumable from its checkpoint with the replay; a finished run is not
trained again; a stopped study goes on where its runs' last synced checkpoints are). Then, from the runs'
own evaluations (``evaluations.json``: the task policy's mean action every --eval-every env steps), it
writes OUT.{md,csv,json,png}: every seed's curve, mean ± std over the seeds, the final evaluation return
and the area under the curve, per seed and as mean ± std.

Runs that have not reached the budget yet (a study stopped at a session's end) are compared at the
*common* budget: the last evaluation step that every run of the table has reached, so that no method is
credited with more training than another; the table says how far each run is.
"""
from __future__ import annotations

import argparse
import csv
import json
import shlex
import sys
from pathlib import Path

import numpy as np

from cure.config import ACTION_REPEAT, PRESETS, SRL_MODELS
from cure.r1 import train_study, trained, training_options

# The two runs of a seed: the baseline and sac_ae+CuRe at the thesis's p_c (Algorithm 1: 0.2).
METHODS = {"sac_ae": "sac_ae", "cure": "cure"}  # method: its run directory's name
EVALUATIONS = "evaluations.json"


def study_specs(a: argparse.Namespace) -> list:
    """One sweep run (policy_node.sweep.RunSpec) per cure.train run: per seed a sac_ae and a CuRe run."""
    from policy_node.sweep import RunSpec

    options = training_options(a)
    # sac_ae has no curious agent: --p-c is the CuRe runs' alone.
    curious = [] if a.p_c is None else ["--p-c", str(a.p_c)]
    threads = str(max(1, int(a.cpus_per_run)))
    return [RunSpec(name=f"{a.task}/seed{seed}/{name}", steps=a.steps, trainer="cure", num_cpus=a.cpus_per_run,
                    num_gpus=a.gpus_per_run,
                    train=("cure.train", "--algo", algo, "--srl", a.srl, "--task", a.task, "--preset", a.preset,
                           "--seed", str(seed), *(curious if algo == "cure" else []), *options,
                           "--device", a.device, "--threads", threads, "--no-progress", "--run-dir", "{run}"))
            for seed in a.seeds for algo, name in METHODS.items()]


def read_curve(run: Path) -> list[tuple[int, float]]:
    """(env steps, mean evaluation return) of every evaluation a run has recorded so far."""
    path = run / EVALUATIONS
    if not path.is_file():
        return []
    return [(int(e["env_steps"]), float(e["mean_return"])) for e in json.loads(path.read_text())]


def area_under_curve(curve: list[tuple[int, float]]) -> float:
    """Trapezoidal area of the return over env steps from the first evaluation to the last, divided by
    that span: the curve's mean return (one number per run, comparable between budgets)."""
    steps = np.array([s for s, _ in curve], dtype=float)
    values = np.array([v for _, v in curve], dtype=float)
    if len(curve) < 2:
        return float(values[0]) if len(curve) else float("nan")
    return float(np.sum((values[1:] + values[:-1]) / 2 * np.diff(steps)) / (steps[-1] - steps[0]))


def common_budget(curves: dict[str, list[tuple[int, float]]]) -> int | None:
    """The last evaluation step every run has reached (None: some run has no evaluation yet)."""
    if not curves or any(not c for c in curves.values()):
        return None
    last = min(c[-1][0] for c in curves.values())
    shared = set.intersection(*({s for s, _ in c} for c in curves.values()))
    reached = [s for s in shared if s <= last]
    return max(reached) if reached else None


def summarise(curves: dict[str, dict[int, list[tuple[int, float]]]], budget: int) -> dict:
    """Per method: per-seed final return (at ``budget``) and AUC up to it, and mean ± std over seeds
    (numpy's std, ddof 0, as cure.r1)."""
    out: dict = {}
    for method, seeds in curves.items():
        rows = {}
        for seed, curve in seeds.items():
            cut = [(s, v) for s, v in curve if s <= budget]
            rows[seed] = {"final_return": cut[-1][1], "auc_mean_return": area_under_curve(cut),
                          "evaluations": len(cut)}
        stats = {}
        for key in ("final_return", "auc_mean_return"):
            values = [r[key] for r in rows.values()]
            stats[key] = {"mean": float(np.mean(values)), "std": float(np.std(values)), "seeds": len(values)}
        out[method] = {"seeds": rows, **stats}
    return out


def run_study(p: argparse.ArgumentParser, a: argparse.Namespace, command: str) -> int:
    from policy_node.sweep import read_record

    a.steps = a.steps if a.steps is not None else PRESETS[a.preset].total_env_steps
    if a.steps < 1:
        p.error("--steps must be at least 1")
    results = train_study(p, a, study_specs(a))
    curves: dict[str, dict[int, list]] = {m: {} for m in METHODS}
    runs: dict[str, dict] = {}
    for seed in a.seeds:
        for method, name in METHODS.items():
            run = a.runs / a.task / f"seed{seed}" / name
            curve = read_curve(run)
            record = read_record(run)
            runs[f"{method}/seed{seed}"] = {
                "dir": str(run), "finished": trained(run, a.steps), "status": record.get("status", ""),
                "error": (record.get("error", "").strip().splitlines() or [""])[-1],
                "evaluated_env_steps": curve[-1][0] if curve else 0}
            curves[method][seed] = curve
    flat = {f"{m}/seed{s}": c for m, seeds in curves.items() for s, c in seeds.items()}
    budget = common_budget(flat)
    if budget is None:
        print("cure_r2: some run has no evaluation yet; nothing to compare", file=sys.stderr)
        return 1
    study = {"command": command, "task": a.task, "preset": a.preset, "srl": a.srl, "steps": a.steps,
             "p_c": a.p_c if a.p_c is not None else PRESETS[a.preset].p_curious,
             "eval_every": a.eval_every if a.eval_every is not None else PRESETS[a.preset].eval_every_env_steps,
             "eval_episodes": PRESETS[a.preset].eval_episodes, "seeds": a.seeds, "common_budget": budget,
             "runs": runs, "curves": {m: {str(s): c for s, c in seeds.items()} for m, seeds in curves.items()},
             "summary": {m: {**v, "seeds": {str(s): r for s, r in v["seeds"].items()}}
                         for m, v in summarise(curves, budget).items()}}
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.with_suffix(".json").write_text(json.dumps(study, indent=1) + "\n")
    a.out.with_suffix(".md").write_text(markdown(study))
    write_csv(study, a.out.with_suffix(".csv"))
    plot(study, a.out.with_suffix(".png"))
    print(markdown(study))
    return 1 if any(r.status == "failed" for r in results.values()) else 0


def markdown(study: dict) -> str:
    s = study["summary"]
    lines = ["# R2: sac_ae against sac_ae+CuRe during RL (Fig. 5.3's direction)", "",
             f"Task {study['task']}, preset {study['preset']}, SRL model {study['srl']}, CuRe with p_c = "
             f"{study['p_c']}, seeds {', '.join(map(str, study['seeds']))}. Every {study['eval_every']} env steps "
             f"the task policy's mean action is evaluated over {study['eval_episodes']} episodes. Compared at "
             f"**{study['common_budget']} env steps**, the last evaluation every run has reached (budget "
             f"{study['steps']}). Final: the evaluation return there; AUC: the area under the evaluation "
             "curve up to there divided by its span (the curve's mean return). `mean ± std` over the seeds "
             "(ddof 0).", "", "Regenerate: `" + study["command"] + "`", "",
             "| method | seed | final return | AUC (mean return) | evaluations |", "|---|---|---|---|---|"]
    for method, v in s.items():
        for seed, r in v["seeds"].items():
            lines.append(f"| {method} | {seed} | {r['final_return']:.1f} | {r['auc_mean_return']:.1f} | "
                         f"{r['evaluations']} |")
        lines.append(f"| {method} | mean ± std ({v['final_return']['seeds']} seeds) | "
                     f"{v['final_return']['mean']:.1f} ± {v['final_return']['std']:.1f} | "
                     f"{v['auc_mean_return']['mean']:.1f} ± {v['auc_mean_return']['std']:.1f} | |")
    lines += ["", "## Runs", ""]
    for key, r in study["runs"].items():
        state = "finished" if r["finished"] else (f"failed: {r['error']}" if r["status"] == "failed" else "not finished")
        lines.append(f"- {key}: evaluated up to {r['evaluated_env_steps']} of {study['steps']} env steps, {state}")
    lines.append("")
    return "\n".join(lines)


def write_csv(study: dict, path: Path) -> None:
    """One row per run and evaluation: method, seed, env steps, mean evaluation return."""
    with open(path, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["method", "seed", "env_steps", "mean_return"])
        for method, seeds in study["curves"].items():
            for seed, curve in seeds.items():
                for steps, value in curve:
                    writer.writerow([method, seed, steps, f"{value:.6g}"])


def plot(study: dict, path: Path, colors: tuple[str, ...] = ("tab:blue", "tab:red"),
         xlabel: str = "environment steps", title: str | None = None) -> None:
    """Every seed's evaluation curve (thin) and mean ± std over the seeds per method, up to the common budget."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6, 3.6))
    budget = study["common_budget"]
    for (method, seeds), color in zip(study["curves"].items(), colors):
        grid = sorted(set.intersection(*({st for st, _ in c if st <= budget} for c in seeds.values())))
        table = np.array([[dict(c)[st] for st in grid] for c in seeds.values()])
        for seed, curve in seeds.items():
            ax.plot(*zip(*curve), color=color, alpha=0.3, lw=0.8)
        mean, std = table.mean(axis=0), table.std(axis=0)
        ax.plot(grid, mean, color=color, lw=2, label=f"{method} (mean ± std, {len(seeds)} seeds)")
        ax.fill_between(grid, mean - std, mean + std, color=color, alpha=0.15)
    ax.axvline(budget, color="0.5", ls=":", lw=1)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("evaluation return")
    ax.set_title(title or f"{study['task']}, preset {study['preset']}: thin lines are the seeds", fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def add_study_arguments(p: argparse.ArgumentParser, runs: Path, runs_help: str, srl_help: str | None = None) -> None:
    """The options a study of one task over seeds shares (cure_r2, cure_t51), the sweep runner's included."""
    p.add_argument("--task", choices=sorted(ACTION_REPEAT), default="reacher_easy")
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2], help="training seeds")
    p.add_argument("--preset", choices=sorted(PRESETS), default="thesis")
    p.add_argument("--srl", choices=SRL_MODELS, default="rae", help=srl_help)
    p.add_argument("--steps", type=int, default=None,
                   help="environment steps of each run (default: the preset's, 500 000 at thesis and reduced)")
    p.add_argument("--init-samples", type=int, default=None, help="random-action transitions before training")
    p.add_argument("--eval-every", type=int, default=None, help="environment steps between evaluations")
    p.add_argument("--checkpoint-every", type=int, default=None,
                   help="episodes between a run's checkpoints (what a killed run resumes from)")
    p.add_argument("--device", default="cpu", help="cpu or cuda (with --gpus-per-run > 0)")
    p.add_argument("--runs", type=Path, default=runs, help=runs_help)
    p.add_argument("--no-train", action="store_true", help="only gather what the runs have recorded so far")
    from policy_node.sweep import add_arguments
    add_arguments(p)
    p.add_argument("--out", type=Path, required=True, help="output path without suffix")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="cure_r2", description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    add_study_arguments(p, Path("runs/cure/r2"), "runs root: <runs>/<task>/seed<k>/{sac_ae,cure}")
    p.add_argument("--p-c", type=float, default=None, help="probability that the curious policy acts (CuRe runs)")
    a = p.parse_args(argv)
    return run_study(p, a, "python -m cure.r2 " + shlex.join(sys.argv[1:] if argv is None else argv))


if __name__ == "__main__":
    sys.exit(main())
