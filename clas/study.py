"""clas_study: CLAS and its SAC baselines × seeds on one lifting scene, each run on Ray, one table at the end.

    clas_study --scene dual-arm-lift --methods clas single full_dec shared_q --seeds 0 1 2 --preset smoke \
        --steps 20000 --warmup 4000 --runs runs/clas/study_dual --out clas/results/dual_lift

Each (method, seed) is one ``clas.train`` run of the sweep runner (``policy_node.sweep``: resumable
from its checkpoint with the replay, a finished run is not trained again), followed by ``clas.report``
on the run alone, which evaluates its final deterministic policy (and, for CLAS, with v_c masked) into
``<run>/final.json``. The driver then writes ``OUT.{md,json,png}`` from those records: a row per run,
mean ± std over the seeds per method, and the evaluation curves (mean ± std over the seeds).
``--no-train`` writes the table from the runs that finished, whatever is still missing.
"""
from __future__ import annotations

import argparse
import json
import shlex
import sys
import textwrap
from pathlib import Path
from typing import Any

import numpy as np

from clas.config import CONTROLS, METHODS
from clas.envs import SCENES

FINAL = "final"  # <run>/final.json: clas.report's record of the run alone


def run_name(method: str, seed: int) -> str:
    return f"{method}/seed{seed}"


def specs(a: argparse.Namespace) -> list:
    from policy_node.sweep import RunSpec
    out = []
    # Seed-major: with fewer CPUs than runs, whole seeds of every method finish first.
    for seed in a.seeds:
        for method in a.methods:
            train = ["clas.train", "--scene", a.scene, "--method", method, "--seed", str(seed),
                     "--preset", a.preset, "--run-dir", "{run}", "--no-progress", "--threads", "1"]
            for option, value in (("--warmup", a.warmup), ("--episode-steps", a.episode_steps),
                                  ("--physics-dt", a.physics_dt), ("--control", a.control)):
                if value is not None:
                    train += [option, str(value)]
            evaluate = ["clas.report", "--run-dir", "{run}", "--out", "{run}/" + FINAL,
                        "--label", f"{a.scene} {method} seed {seed}", "--episodes", str(a.episodes)]
            if a.disturbance is not None:
                evaluate += ["--disturbance", *(format(x, "g") for x in a.disturbance)]
            out.append(RunSpec(run_name(method, seed), tuple(train), a.steps, trainer="clas",
                               evaluate=tuple(evaluate), num_cpus=a.cpus_per_run, num_gpus=a.gpus_per_run))
    return out


def gather(runs: Path, methods: list[str], seeds: list[int]) -> list[dict[str, Any]]:
    """The final records of the runs that finished (training and evaluation), in method-then-seed order."""
    records = []
    for method in methods:
        for seed in seeds:
            path = runs / run_name(method, seed) / f"{FINAL}.json"
            if path.is_file():
                records.append(json.loads(path.read_text())["runs"][0])
    return records


def _mean_std(values: list[float]) -> str:
    return f"{np.mean(values):.1f} ± {np.std(values):.1f}" if values else "—"


def table(records: list[dict[str, Any]], methods: list[str], seeds: list[int], label: str, command: str) -> str:
    first = records[0]["config"]
    lines = [f"# {label}", "", f"Regenerate: `{command}`", "",
             f"Scene `{first['scene']}`, {first['max_episode_steps']}-step episodes (a return is at most "
             f"{first['max_episode_steps']}). Final policy: deterministic, {len(records[0]['final']['returns'])} "
             "episodes on fixed seeds. Mean ± std over the seeds (population std); a seed's value is the mean over its "
             "episodes.", "",
             "| method | seeds done | final return | final success | v_c masked (CLAS) | disturbed return | "
             "disturbed success | best evaluation | best networks: return | best networks: success |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    by_method = {m: [r for r in records if r["config"]["method"] == m] for m in methods}
    for method, recs in by_method.items():
        masked = [r["final_v_c_masked"]["mean_return"] for r in recs if r.get("final_v_c_masked")]
        best = [max(e["mean_return"] for e in r["evaluations"]) for r in recs if r["evaluations"]]
        hit = [r["final_disturbed"] for r in recs if r.get("final_disturbed")]
        kept = [r["best"] for r in recs if r.get("best")]
        lines.append(f"| {method} | {len(recs)} of {len(seeds)} | "
                     f"{_mean_std([r['final']['mean_return'] for r in recs])} | "
                     f"{_mean_std([r['final']['success_rate'] for r in recs]) if recs else '—'} | "
                     f"{_mean_std(masked) if method == 'clas' else '—'} | "
                     f"{_mean_std([h['mean_return'] for h in hit])} | {_mean_std([h['success_rate'] for h in hit])} | "
                     f"{_mean_std(best)} | {_mean_std([k['mean_return'] for k in kept])} | "
                     f"{_mean_std([k['success_rate'] for k in kept])} |")
    lines += ["", "Per run:", "", "| method | seed | steps | warm-up | final return | final success | v_c masked | "
              "disturbed return, success | best networks: steps, return, success, disturbed return |",
              "|---|---|---|---|---|---|---|---|---|"]
    for r in records:
        c, f, m, h = r["config"], r["final"], r.get("final_v_c_masked"), r.get("final_disturbed")
        lines.append(f"| {c['method']} | {c['seed']} | {r['steps']} | {c['warmup_steps']} | "
                     f"{f['mean_return']:.1f} ± {f['std_return']:.1f} | {f['success_rate']:.2f} | "
                     f"{'—' if m is None else format(m['mean_return'], '.1f')} | "
                     f"{'—' if h is None else format(h['mean_return'], '.1f') + ', ' + format(h['success_rate'], '.2f')} | "
                     f"{_best_text(r)} |")
    if any(r.get("best") for r in records):
        lines += ["", "Best networks: each run's networks at its evaluation with the highest mean return during "
                  "training (clas.train's best.pt, chosen on that evaluation's few episodes), evaluated like the final ones."]
    hit = next((r["final_disturbed"] for r in records if r.get("final_disturbed")), None)
    if hit is not None:
        lines += ["", f"Disturbed: Fig. 8.6's test, a force of magnitude U({hit['disturbance'][0]:g}, "
                  f"{hit['disturbance'][1]:g}) N in a random direction on the pot during steps 10-100 of each "
                  "evaluation episode."]
    physics = {r["config"].get("physics_dt") for r in records}
    lines += ["", "Physics step: " + ", ".join("2 ms (the scene's)" if dt is None else f"{dt * 1e3:g} ms"
                                               for dt in sorted(physics, key=lambda x: x or 0.002)) + "."]
    return "\n".join(lines) + "\n"


def _best_text(r: dict[str, Any]) -> str:
    b = r.get("best")
    if not b:
        return "—"
    d = r.get("best_disturbed")
    return (f"{r['best_steps']}, {b['mean_return']:.1f}, {b['success_rate']:.2f}, "
            f"{'—' if d is None else format(d['mean_return'], '.1f')}")


def plot(records: list[dict[str, Any]], methods: list[str], label: str, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6.5, 3.8))
    for k, method in enumerate(methods):
        curves = [r["evaluations"] for r in records if r["config"]["method"] == method and r["evaluations"]]
        if not curves:
            continue
        n = min(len(c) for c in curves)  # the evaluation points every seed has
        steps = np.array([e["steps"] for e in curves[0][:n]])
        returns = np.array([[e["mean_return"] for e in c[:n]] for c in curves])
        mean, std = returns.mean(axis=0), returns.std(axis=0)
        ax.plot(steps, mean, "-o", ms=3, color=f"C{k}", label=f"{method} ({len(curves)} seeds)")
        ax.fill_between(steps, mean - std, mean + std, color=f"C{k}", alpha=0.15)
    ax.axvline(records[0]["config"]["warmup_steps"], color="grey", ls="--", lw=1, label="end of warm-up")
    ax.set_xlabel("environment steps")
    ax.set_ylabel("evaluation return (mean ± std over seeds)")
    ax.set_title("\n".join(textwrap.wrap(label, 80)), fontsize=8)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def write(records: list[dict[str, Any]], a: argparse.Namespace, command: str) -> None:
    if not records:
        raise SystemExit(f"clas_study: no run under {a.runs} has finished; nothing to tabulate")
    a.out.parent.mkdir(parents=True, exist_ok=True)
    label = a.label or f"CLAS and baselines on {a.scene}, {a.preset} preset"
    a.out.with_suffix(".json").write_text(json.dumps(
        {"label": label, "command": command, "methods": a.methods, "seeds": a.seeds, "runs": records}, indent=1) + "\n")
    md = table(records, a.methods, a.seeds, label, command)
    a.out.with_suffix(".md").write_text(md)
    plot(records, a.methods, label, a.out.with_suffix(".png"))
    print(md)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="clas_study", description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--scene", choices=sorted(SCENES), default="dual-arm-lift")
    # laser is opt-in (--methods laser ...): the default stays the four methods of issue #23's comparison, so a
    # study resumed without --methods does not grow.
    p.add_argument("--methods", nargs="+", choices=METHODS, default=[m for m in METHODS if m != "laser"])
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    p.add_argument("--preset", choices=("thesis", "smoke"), default="smoke")
    p.add_argument("--steps", type=int, required=True, help="environment steps of each run")
    p.add_argument("--warmup", type=int, default=None, help="random-action steps (default: the preset's)")
    p.add_argument("--episode-steps", type=int, default=None, help="episode length (default: the thesis's 500)")
    p.add_argument("--episodes", type=int, default=10, help="evaluation episodes of each final policy")
    p.add_argument("--physics-dt", type=float, default=None, help="MuJoCo step in s (default: the scene's 0.002)")
    p.add_argument("--control", choices=CONTROLS, default=None,
                   help="what turns actions into torques (clas_train --control; default: the velocity actuators)")
    p.add_argument("--disturbance", type=float, nargs=2, metavar=("LOW", "HIGH"), default=None,
                   help="also evaluate each final policy under Fig. 8.6's force on the pot, magnitude U(LOW, HIGH) N")
    p.add_argument("--runs", type=Path, default=Path("runs/clas/study"), help="runs root: <runs>/<method>/seed<k>")
    p.add_argument("--out", type=Path, required=True, help="output path without suffix")
    p.add_argument("--label", default="", help="the table's title")
    p.add_argument("--no-train", action="store_true", help="only tabulate the runs that finished")
    from policy_node.sweep import Sweep, add_arguments, summary
    add_arguments(p)
    a = p.parse_args(argv)
    if a.steps < 1 or a.episodes < 1:
        p.error("--steps and --episodes must be >= 1")
    # The study's command: --no-train only tabulates what the same command trains.
    command = "clas_study " + shlex.join(a for a in (sys.argv[1:] if argv is None else argv) if a != "--no-train")
    status = 0
    if not a.no_train:
        results = Sweep(specs(a), a.runs, a.ray_address, a.num_cpus).run()
        print(summary(results), file=sys.stderr)
        status = int(any(r.status == "failed" for r in results.values()))
    write(gather(a.runs, a.methods, a.seeds), a, command)
    return status


if __name__ == "__main__":
    sys.exit(main())
