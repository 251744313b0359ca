"""The action-space study of one task: runs, the Table 6.1-like table, learning curves.

Table 6.1 of the thesis reports the episodic reward (ER) at several stages of
training, mean ± std over seeds. Here a stage is a fraction i / stages of the
study's step budget; the ER of a run at a stage is the mean return of its
training episodes that ended in the last half-stage before it (the reward of
the exploring policy, as in the thesis, not of a separate evaluation). The
table also carries the evaluation figures (SR, ACC, ECV, NTE; see
:mod:`policy_node.evaluation`) of the final models, mean ± std over seeds.

A run trained longer than the budget (e.g. the shipped JV policy) still
reports its ER at the study's stages; its evaluation is of its final model
(the table's ``steps`` column says how many steps that is).
"""
from __future__ import annotations

import csv
import json
import sys
from pathlib import Path

import numpy as np

from policy_node.curves import band
from policy_node.training import read_episodes


def stage_rewards(out_dir: Path, budget: int, stages: int) -> list[float]:
    steps, returns = read_episodes(out_dir)
    half = budget / stages / 2.0
    values = []
    for i in range(1, stages + 1):
        end = budget * i / stages
        sel = (steps > end - half) & (steps <= end)
        values.append(float(np.mean(returns[sel])) if np.any(sel) else float("nan"))
    return values


def study_specs(task: str, spaces: list[str], seeds: list[int], steps: int, control_hz: int, profile: str,
                checkpoint_every: int | None = None, cpus: float = 1.0, gpus: float = 0.0) -> list:
    """The sweep of a study: one run per (space, seed), trained by ``policy_train`` and evaluated
    (``study_eval.json``) on the node that trains it."""
    from policy_node.sweep import RunSpec

    every = [] if checkpoint_every is None else ["--checkpoint-every", str(checkpoint_every)]
    return [RunSpec(name=f"{task}/{space}/seed{seed}", steps=steps, trainer="ppo", num_cpus=cpus, num_gpus=gpus,
                    train=("policy_node.cli", "--task", task, "--space", space, "--seed", str(seed),
                           "--control-hz", str(control_hz), "--profile", profile, "--out", "{run}", *every),
                    evaluate=("policy_node.study", "--evaluate", "{run}", "--profile", profile))
            for space in spaces for seed in seeds]


def _evaluation(out_dir: Path, profile: str | None = None, refresh: bool = False) -> dict:
    """Cached evaluation of a run's final model (recomputed when the model is newer)."""
    from stable_baselines3 import PPO

    from policy_node.evaluation import evaluate, json_safe
    from policy_node.policy_store import controller_config

    cache, model_path = out_dir / "study_eval.json", out_dir / "model.zip"
    if cache.is_file() and not refresh and cache.stat().st_mtime >= model_path.stat().st_mtime:
        return json.loads(cache.read_text())[0]
    meta = json.loads((out_dir / "train.json").read_text())
    summary = evaluate(PPO.load(model_path, device="cpu"), meta["task"], meta["action_space"],
                       profile=profile or meta["profile"], control_hz=meta["control_hz"], progress=False,
                       controller_config=controller_config(meta))
    summary["steps"], summary["seed"] = meta["steps"], meta["seed"]
    cache.write_text(json.dumps(json_safe([summary]), indent=1) + "\n")
    return json.loads(cache.read_text())[0]


def _pm(values: list[float], fmt: str = ".0f") -> str:
    arr = np.array([v for v in values if v is not None and np.isfinite(v)], dtype=float)
    if arr.size == 0:
        return "–"
    return f"{np.mean(arr):{fmt}} ± {np.std(arr):{fmt}}"


def learning_curves_png(curves: dict[str, list[tuple[np.ndarray, np.ndarray]]], budget: int, path: Path,
                        title: str) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9, 5.5))
    cmap = plt.get_cmap("tab20")
    for i, (space, runs) in enumerate(curves.items()):
        centres, mean, std = band(runs, budget)
        ax.plot(centres, mean, label=space, color=cmap(i), lw=1.5)
        ax.fill_between(centres, mean - std, mean + std, color=cmap(i), alpha=0.15)
    ax.set_xlabel("environment steps (60 Hz policy steps)")
    ax.set_ylabel("episodic reward")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(ncol=2, fontsize=8, loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def space_groups(spaces: list[str]) -> dict[str, dict[str, list[str]]]:
    """The aggregations of Fig. 6.4: per aspect, the spaces of each group.

    joint vs Cartesian (all spaces); position vs velocity vs torque, among the joint spaces (the
    thesis's bottom plot: "Among joint action spaces"); base vs OI vs MI, without JT (torque has no
    delta variants, so it would weigh on the base group alone; our choice, the thesis does not say)."""
    def base(space: str) -> str:
        return space.split("_")[-1]

    def integration(space: str) -> str:
        return space.split("_")[0] if "_" in space else "base"

    joint = [s for s in spaces if base(s).startswith("J")]
    return {
        "joint vs Cartesian": {"joint": joint, "Cartesian": [s for s in spaces if base(s).startswith("C")]},
        "order (joint spaces)": {name: [s for s in joint if base(s).endswith(letter)]
                                 for name, letter in (("position", "P"), ("velocity", "V"), ("torque", "T"))},
        "integration (without JT)": {name: [s for s in spaces if s != "JT" and integration(s) == name]
                                     for name in ("base", "OI", "MI")},
    }


def grouped_curves_png(curves: dict[str, list[tuple[np.ndarray, np.ndarray]]], budget: int, path: Path,
                       title: str) -> None:
    """Fig. 6.4-like: one panel per aspect of :func:`space_groups`, each group's training reward as the
    mean ± std over all its runs (every space and seed of the group, binned as in learning_curves_png)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    aspects = space_groups(list(curves))
    fig, axes = plt.subplots(1, len(aspects), figsize=(15, 4.5), sharey=True)
    for ax, (aspect, groups) in zip(axes, aspects.items()):
        for name, members in groups.items():
            runs = [run for space in members for run in curves.get(space, [])]
            if not runs:
                continue
            centres, mean, std = band(runs, budget)
            line, = ax.plot(centres, mean, lw=1.5, label=f"{name} ({len(runs)} runs)")
            ax.fill_between(centres, mean - std, mean + std, color=line.get_color(), alpha=0.15)
        ax.set_title(aspect)
        ax.xaxis.set_major_formatter(matplotlib.ticker.FuncFormatter(lambda x, _: f"{x / 1000:g} k"))
        ax.set_xlabel("environment steps (60 Hz policy steps)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="lower right")
    axes[0].set_ylabel("episodic reward")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def trained(run: Path) -> bool:
    """A run whose training finished (its model and complete ``train.json``), by a sweep or by hand."""
    record = Path(run) / "train.json"
    return (Path(run) / "model.zip").is_file() and record.is_file() and "status" not in json.loads(record.read_text())


def run_study(task: str, spaces: list[str], seeds: list[int], steps: int, stages: int,
              train_missing: bool, ship_best: bool, out: Path, control_hz: int, profile: str,
              runs: Path, ray_address: str = "local", num_cpus: int | None = None, cpus_per_run: float = 1.0,
              gpus_per_run: float = 0.0, checkpoint_every: int | None = None, progress: bool = True) -> dict:
    """Train the study's missing runs on Ray (:mod:`policy_node.sweep`), then write its table and curves
    from the runs' records under ``runs``."""
    from policy_node.run_dirs import run_dir
    from policy_node.policy_store import ship
    from policy_node.sweep import Sweep, summary

    results = {}
    if train_missing:
        specs = study_specs(task, spaces, seeds, steps, control_hz, profile, checkpoint_every, cpus_per_run,
                            gpus_per_run)
        # Runs trained before (by hand or by an earlier sweep) are kept as they are.
        specs = [s for s in specs if not (trained(Path(runs) / s.name) and (Path(runs) / s.name / "study_eval.json").is_file())]
        results = Sweep(specs, Path(runs), address=ray_address, num_cpus=num_cpus, progress=progress).run()
        print(summary(results), file=sys.stderr)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    stage_steps = [int(steps * i / stages) for i in range(1, stages + 1)]
    rows, curves, best = [], {}, {}
    for space in spaces:
        done = [sd for sd in seeds if trained(run_dir(task, space, sd, runs))]
        if not done:
            continue
        ers, evals = [], []
        curves[space] = []
        for sd in done:
            d = run_dir(task, space, sd, runs)
            ers.append(stage_rewards(d, steps, stages))
            curves[space].append(read_episodes(d))
            e = _evaluation(d, profile)
            evals.append(e)
            key = (e["success_rate"], -e["acc_cm_mean"])
            if space not in best or key > best[space][0]:
                best[space] = (key, d, e)
        ers_arr = np.array(ers)
        rows.append({
            "space": space, "seeds": len(done),
            **{f"ER@{s}": _pm(list(ers_arr[:, i])) for i, s in enumerate(stage_steps)},
            "SR [%]": _pm([e["success_rate"] for e in evals]),
            "ACC [cm]": _pm([e["acc_cm_mean"] for e in evals], ".2f"),
            "ACC median [cm]": _pm([e.get("acc_cm_median", float("nan")) for e in evals], ".2f"),
            "ECV [%]": _pm([e["ecv_pct_mean"] for e in evals]),
            "NTE": _pm([e["nte_mean"] for e in evals], ".3f"),
            "steps": "/".join(str(e.get("steps", "?")) for e in evals),
            "_er": ers, "_eval": [{k: v for k, v in e.items() if k != "per_episode"} for e in evals],
        })
    columns = [c for c in (rows[0].keys() if rows else []) if not c.startswith("_")]
    md = [f"## {task}: episodic reward during training and evaluation of the final policies", "",
          f"Seeds {', '.join(map(str, seeds))} were trained (column `seeds`), ER at {', '.join(map(str, stage_steps))} steps (mean ± std over seeds); "
          f"evaluation of the final models in `{profile}` at {control_hz} Hz control "
          f"({'27-goal grid' if task == 'reach' else 'seeded push episodes'}).", "",
          "| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    md += ["| " + " | ".join(str(r[c]) for c in columns) + " |" for r in rows]
    (out / f"{task}_study.md").write_text("\n".join(md) + "\n")
    with open(out / f"{task}_study.csv", "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["space", "seed", *[f"ER@{s}" for s in stage_steps], "steps", "SR", "ACC_cm", "ECV_pct", "NTE"])
        for r in rows:
            for er, e in zip(r["_er"], r["_eval"]):
                writer.writerow([r["space"], e.get("seed", ""), *[f"{v:.2f}" for v in er], e.get("steps", ""),
                                 f"{e['success_rate']:.1f}", f"{e['acc_cm_mean']:.3f}", f"{e['ecv_pct_mean']:.2f}",
                                 "" if e["nte_mean"] is None else f"{e['nte_mean']:.5f}"])
    if curves:
        learning_curves_png(curves, steps, out / f"{task}_learning_curves.png",
                            f"{task}: training episodic reward (mean ± std over seeds)")
        grouped_curves_png(curves, steps, out / f"{task}_grouped_curves.png",
                           f"{task}: training episodic reward by group (mean ± std over the group's runs)")
    if ship_best:
        for space, (_, d, e) in best.items():
            print(f"shipped {ship(d, e)}")
    print((out / f"{task}_study.md").read_text())
    return {"rows": rows, "best": {k: str(v[1]) for k, v in best.items()}, "runs": results}


def evaluate_main(argv: list[str] | None = None) -> int:
    """``python -m policy_node.study --evaluate RUN``: the study's evaluation of one run (a sweep's
    evaluation step, on the node that trained it)."""
    import argparse

    p = argparse.ArgumentParser(prog="python -m policy_node.study")
    p.add_argument("--evaluate", type=Path, required=True, help="run directory with model.zip and train.json")
    p.add_argument("--profile", default=None)
    args = p.parse_args(argv)
    summary = _evaluation(args.evaluate, args.profile)
    print(json.dumps({k: v for k, v in summary.items() if k != "per_episode"}))
    return 0


if __name__ == "__main__":
    sys.exit(evaluate_main())
