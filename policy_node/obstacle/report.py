"""Training curves (success rate and average episode return over env steps, PNG) and the table:
a row per run, then mean ± std over the seeds of each (mode, obstacles), RPL against VL over seeds (exact
permutation test) and the latent ablations over seeds; markdown, CSV and JSON.
Over seeds: Fig. 7.4 (return and success, mean ± std bands per (mode, obstacles)) and Fig. B.1 (the four
reward terms of Eq. 7.5 summed per episode, the same bands), both from the runs' ``episodes.csv``."""
from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np

from policy_node.curves import CURVE_BINS, band
from policy_node.obstacle.training import TERMS, read_episodes
from sim_bridge.obstacles import KINDS

WINDOW = 20  # episodes, the thesis's running-mean window
THESIS = {("RPL", 1): "84 ± 6", ("VL", 1): "39 ± 27", ("RPL", 3): "72"}  # (mode, obstacles): success %


def running_mean(x: np.ndarray, window: int = WINDOW) -> np.ndarray:
    c = np.cumsum(np.insert(np.asarray(x, float), 0, 0.0))
    n = np.minimum(np.arange(1, len(x) + 1), window)
    return (c[1:] - c[np.maximum(np.arange(1, len(x) + 1) - window, 0)]) / n


def write_report(runs: list[Path], out: Path, eval_json: Path | None = None) -> list[Path]:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    out.mkdir(parents=True, exist_ok=True)
    fig, (ax_r, ax_s) = plt.subplots(1, 2, figsize=(12, 6))
    rows = []
    for run in runs:
        ep = read_episodes(run)
        record = json.loads((Path(run) / "train.json").read_text())
        label = Path(run).name  # mode, obstacles, seed (and what tells runs of one seed apart)
        ax_r.plot(ep["timesteps"], running_mean(ep["return"]), label=label)
        line, = ax_s.plot(ep["timesteps"], 100 * running_mean(ep["success"]), label=f"{label}, training")
        validation = Path(run) / "evaluations.csv"
        if validation.is_file():
            val = np.genfromtxt(validation, delimiter=",", names=True, ndmin=1)
            if val.size:
                ax_s.plot(val["timesteps"], val["success_rate"], "o--", color=line.get_color(),
                          label=f"{label}, validation (deterministic)")
        last = slice(-WINDOW, None)
        mean = lambda x: float(np.mean(x)) if len(x) else float("nan")  # noqa: E731
        rows.append({"run": Path(run).name, "mode": record["config"]["mode"], "steps": record["steps"],
                     "obstacles": int(record["config"].get("n_obstacles", 1)),
                     "episodes": len(ep["return"]), "train_success_last20": 100 * mean(ep["success"][last]),
                     "train_collision_last20": 100 * mean(ep["collision"][last]),
                     "train_return_last20": mean(ep["return"][last]),
                     "wall_min": record["wall_time_s"] / 60})
    ax_s.set_ylim(-2, 100)
    for ax, title in ((ax_r, f"average episode return (running mean, {WINDOW} episodes)"),
                      (ax_s, f"success rate % (training: running mean, {WINDOW} episodes)")):
        ax.set_xlabel("environment steps (60 Hz)")
        ax.xaxis.set_major_formatter(matplotlib.ticker.FuncFormatter(lambda x, _: f"{x / 1000:.0f} k"))
        ax.set_title(title, fontsize=10)
        ax.grid(alpha=0.3)
    ax_r.legend(fontsize=8)
    # Below the axes: with several runs a legend inside would hide the curves.
    ax_s.legend(fontsize=7, ncol=2, loc="upper center", bbox_to_anchor=(0.5, -0.15))
    fig.tight_layout()
    png = out / "training_curves.png"
    fig.savefig(png, dpi=110)
    plt.close(fig)
    evals = json.loads(eval_json.read_text()) if eval_json else []
    by_name = {e["name"]: e for e in evals if e.get("latent", "real") == "real"}
    lines = ["| run | mode | env steps | train episodes | train success, last 20 (%) | train collisions, last 20 (%) "
             "| eval success (%) | eval collisions (%) | eval near goal (%) | eval return | thesis success (%) |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        e = by_name.get(r["run"], {})
        fmt = lambda k: f"{e[k]:.0f}" if k in e else "-"  # noqa: E731
        lines.append(f"| {r['run']} | {r['mode']} | {r['steps']} | {r['episodes']} | {r['train_success_last20']:.0f} "
                     f"| {r['train_collision_last20']:.0f} | {fmt('success_rate')} | {fmt('collision_rate')} "
                     f"| {fmt('near_goal_rate')} | {e.get('mean_return', float('nan')):.1f} "
                     f"| {THESIS.get((r['mode'], r['obstacles']), '-')} |")
    for e in evals:
        if e["mode"] == "baseline":
            lines.append(f"| {e['name']} | - | 0 | - | - | - | {e['success_rate']:.0f} | {e['collision_rate']:.0f} "
                         f"| {e['near_goal_rate']:.0f} | {e['mean_return']:.1f} | - |")
    lines += ["", *group_table(rows, by_name), *seed_comparison(rows, by_name), *ablation_table(evals),
              *ablation_over_seeds(evals)]
    with open(out / "results.csv", "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["run", "mode", "obstacles", "steps", "episodes", "train_success_last20",
                         "train_collision_last20", "eval_success", "eval_collision", "eval_near_goal", "eval_return"])
        for r in rows:
            e = by_name.get(r["run"], {})
            writer.writerow([r["run"], r["mode"], r["obstacles"], r["steps"], r["episodes"],
                             f"{r['train_success_last20']:.1f}", f"{r['train_collision_last20']:.1f}",
                             *(f"{e[k]:.2f}" if k in e else "" for k in
                               ("success_rate", "collision_rate", "near_goal_rate", "mean_return"))])
    table = out / "results.md"
    table.write_text("\n".join(lines) + f"\n\nEvaluation: {evals[0]['episodes_n'] if evals else 0} held-out episodes "
                     "per row, deterministic policy.\n")
    (out / "results.json").write_text(json.dumps({"training": rows, "evaluation": [
        {k: v for k, v in e.items() if k != "episodes"} for e in evals]}, indent=2) + "\n")
    return [png, *seed_band_pngs(runs, out), table, out / "results.json"]  # and results.csv beside them


def group_runs(runs: list[Path]) -> dict[str, list[dict[str, np.ndarray]]]:
    """Each run's episodes by what it trained on, labelled "RPL, 1 obstacle(s)" (the layout and the shapes
    added when not the shipped centred layout and all three kinds)."""
    groups: dict[str, list[dict[str, np.ndarray]]] = {}
    for run in runs:
        config = json.loads((Path(run) / "train.json").read_text())["config"]
        label = f"{config['mode']}, {int(config.get('n_obstacles', 1))} obstacle(s)"
        if config.get("obstacle_layout", "centred") != "centred":
            label += f", {config['obstacle_layout']}"
        if set(config.get("obstacle_shapes") or KINDS) != set(KINDS):
            label += ", " + "+".join(config["obstacle_shapes"])
        groups.setdefault(label, []).append(read_episodes(run))
    return dict(sorted(groups.items()))


def seed_band_pngs(runs: list[Path], out: Path) -> list[Path]:
    """``training_bands.png`` (Fig. 7.4: average episode return and training success) and
    ``reward_terms.png`` (Fig. B.1: r_collide, r_goal, r_dist, r_control per episode), each the mean ±
    std over the runs (seeds) of a (mode, obstacles), binned by the env step an episode ended at."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    groups = group_runs(runs)
    budget = max(int(json.loads((Path(r) / "train.json").read_text())["steps"]) for r in runs)
    panels = {"training_bands.png": [("return", "average episode return", 1.0),
                                     ("success", "training success (%)", 100.0)],
              "reward_terms.png": [(f"r_{t}", f"r_{t} per episode", 1.0) for t in TERMS]}
    paths = []
    for name, columns in panels.items():
        fig, axes = plt.subplots(1, len(columns), figsize=(5 * len(columns), 4.2))
        for ax, (column, title, scale) in zip(axes, columns):
            for label, episodes in groups.items():
                centres, mean, std = band([(e["timesteps"], scale * e[column]) for e in episodes], budget)
                line, = ax.plot(centres, mean, lw=1.5, label=f"{label}, {len(episodes)} seed(s)")
                ax.fill_between(centres, mean - std, mean + std, color=line.get_color(), alpha=0.2)
            ax.set_title(title, fontsize=10)
            ax.set_xlabel("environment steps (60 Hz)")
            ax.xaxis.set_major_formatter(matplotlib.ticker.FuncFormatter(lambda x, _: f"{x / 1000:.0f} k"))
            ax.grid(alpha=0.3)
        axes[0].legend(fontsize=8)
        fig.suptitle("mean ± std over seeds; each seed's episodes averaged per bin of "
                     f"{budget / CURVE_BINS / 1000:g} k steps", fontsize=9)
        fig.tight_layout()
        fig.savefig(out / name, dpi=110)
        plt.close(fig)
        paths.append(out / name)
    return paths


def _p(p: float) -> str:
    return "< 0.001" if p < 0.001 else f"{p:.3f}"


def _pm(values: list[float]) -> str:
    arr = np.array([v for v in values if np.isfinite(v)], dtype=float)
    return f"{np.mean(arr):.0f} ± {np.std(arr):.0f}" if arr.size else "-"


def ablation_table(evals: list[dict]) -> list[str]:
    """Markdown lines: every run's evaluation under each latent it was evaluated with (obstacle_eval --latent)."""
    runs = [e for e in evals if e.get("mode") != "baseline"]
    if not any(e.get("latent", "real") != "real" for e in runs):
        return []
    from panda_common.statistics import mcnemar_exact_p

    real = {e["name"]: e for e in runs if e.get("latent", "real") == "real"}
    lines = ["", "Latent ablation (policy_node.obstacle.evaluation; same held-out episodes). Against the run's own "
             "latents: the episodes that succeed only with the real ones, only with this one, and the exact "
             "McNemar p of that split:", "",
             "| run | latent | eval success (%) | eval collisions (%) | eval return | only real / only this | "
             "McNemar p |", "|---|---|---|---|---|---|---|"]
    for e in runs:
        paired = ""
        own = real.get(e["name"])
        if e.get("latent", "real") != "real" and own is not None and "episodes" in e and "episodes" in own:
            mine = {x["seed"]: bool(x["success"]) for x in e["episodes"]}
            theirs = {x["seed"]: bool(x["success"]) for x in own["episodes"]}
            common = sorted(set(mine) & set(theirs))
            only_real = sum(theirs[k] and not mine[k] for k in common)
            only_this = sum(mine[k] and not theirs[k] for k in common)
            paired = f"{only_real} / {only_this} | {_p(mcnemar_exact_p(only_real, only_this))}"
        lines.append(f"| {e['name']} | {e.get('latent', 'real')} | {e['success_rate']:.0f} | {e['collision_rate']:.0f} "
                     f"| {e['mean_return']:.1f} | {paired or '- | -'} |")
    return lines


def group_table(rows: list[dict], evals: dict[str, dict]) -> list[str]:
    """Markdown lines: mean ± std over the runs (seeds) of each (mode, obstacles)."""
    groups: dict[tuple[str, int], list[dict]] = {}
    for r in rows:
        groups.setdefault((r["mode"], r["obstacles"]), []).append(r)
    lines = ["| mode | obstacles | runs | train success, last 20 (%) | eval success (%) | eval success per run (%) "
             "| eval collisions (%) | thesis success (%) |", "|---|---|---|---|---|---|---|---|"]
    for (mode, n), runs in sorted(groups.items()):
        ev = [evals.get(r["run"], {}) for r in runs]
        per_run = ", ".join(f"{e['success_rate']:.0f}" if "success_rate" in e else "-" for e in ev)
        lines.append(f"| {mode} | {n} | {len(runs)} | {_pm([r['train_success_last20'] for r in runs])} "
                     f"| {_pm([e.get('success_rate', np.nan) for e in ev])} | {per_run} "
                     f"| {_pm([e.get('collision_rate', np.nan) for e in ev])} | {THESIS.get((mode, n), '-')} |")
    return lines


def seed_comparison(rows: list[dict], evals: dict[str, dict]) -> list[str]:
    """Markdown lines: RPL against VL per obstacle count, at the level of seeds (the runs' evaluation
    success rates, exchangeable under no difference): the exact one-sided permutation p-value. Episodes
    of one policy are not independent draws of the method, so this, not a pooled-episode test, is what
    says whether the mode matters; it needs two runs of each mode at least."""
    from panda_common.statistics import permutation_p_greater

    success: dict[tuple[str, int], list[float]] = {}
    for r in rows:
        if "success_rate" in evals.get(r["run"], {}):
            success.setdefault((r["mode"], r["obstacles"]), []).append(evals[r["run"]]["success_rate"])
    lines = []
    for n in sorted({k for _, k in success}):
        rpl, vl = success.get(("RPL", n), []), success.get(("VL", n), [])
        if len(rpl) >= 2 and len(vl) >= 2:
            lines.append(f"RPL above VL on {n} obstacle(s), over runs: {np.mean(rpl):.0f} % vs {np.mean(vl):.0f} % "
                         f"mean eval success ({len(rpl)} vs {len(vl)} runs), exact one-sided permutation "
                         f"p = {_p(permutation_p_greater(rpl, vl))}.")
    return ["", *lines] if lines else []


def ablation_over_seeds(evals: list[dict]) -> list[str]:
    """Markdown lines: eval success under each latent, mean ± std over the runs of a (mode, obstacles),
    where some run was evaluated with another latent than its own."""
    groups: dict[tuple[str, int, str], list[float]] = {}
    for e in evals:
        if e.get("mode") != "baseline":
            groups.setdefault((e["mode"], int(e.get("n_obstacles", 1)), e.get("latent", "real")), []).append(
                e["success_rate"])
    if not any(latent != "real" for _, _, latent in groups) or max(len(v) for v in groups.values()) < 2:
        return []
    lines = ["", "Latent ablation over runs (eval success %, mean ± std; per run in brackets):", "",
             "| mode | obstacles | latent | runs | eval success (%) |", "|---|---|---|---|---|"]
    for (mode, n, latent), values in sorted(groups.items()):
        lines.append(f"| {mode} | {n} | {latent} | {len(values)} | {_pm(values)} "
                     f"({', '.join(f'{v:.0f}' for v in values)}) |")
    return lines
