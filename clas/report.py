"""The record of CLAS and baseline runs: training curves, evaluations, the final policies and, for CLAS,
the v_c-masking ablation (Fig. B.14's analogue), as ``<out>.{json,md,png}``.

    python -m clas.report --run-dir runs/clas/a runs/clas/b --out clas/results/dual_lift_smoke --label "..."
"""
from __future__ import annotations

import argparse
import json
import sys
import textwrap
from pathlib import Path
from typing import Any

import numpy as np

from clas.train import BEST, CHECKPOINT, Trainer, config_from_dict, config_to_dict, setup_torch


def record(run_dir: Path, episodes: int, disturbance: tuple[float, float] | None = None) -> dict[str, Any]:
    """Load the run's checkpoint and evaluate its deterministic policy with and without v_c."""
    config = config_from_dict(json.loads((run_dir / "config.json").read_text()))
    if not (run_dir / CHECKPOINT).is_file():
        raise FileNotFoundError(f"{run_dir} has no {CHECKPOINT}")
    trainer = Trainer(config, run_dir, tensorboard=False, progress=False)
    return {"config": config_to_dict(config), "steps": trainer.steps,
            "episodes": trainer.episodes, "model_updates": trainer.learner.model_updates,
            "sac_updates": trainer.learner.sac_updates, "evaluations": trainer.evaluations,
            "training_episodes": trainer.episode_log,
            "final": trainer.evaluate(episodes),
            "final_v_c_masked": trainer.evaluate(episodes, mask_central=True) if config.method == "clas" else None,
            "final_disturbed": None if disturbance is None else trainer.evaluate(episodes, disturbance=disturbance),
            **_best(trainer, run_dir, episodes, disturbance)}


def _best(trainer: Trainer, run_dir: Path, episodes: int, disturbance: tuple[float, float] | None) -> dict[str, Any]:
    """The same evaluations of the run's best networks (``best.pt``, if the run kept them)."""
    if not (run_dir / BEST).is_file():
        return {}
    steps = trainer.load_networks(run_dir / BEST)
    return {"best_steps": steps, "best": trainer.evaluate(episodes),
            "best_v_c_masked": trainer.evaluate(episodes, mask_central=True) if trainer.cfg.method == "clas" else None,
            "best_disturbed": None if disturbance is None else trainer.evaluate(episodes, disturbance=disturbance)}


def write(records: list[dict[str, Any]], out: Path, label: str, note: str = "") -> None:
    """One record of one or several runs (methods, seeds): ``out``.json (everything), .md (tables), .png
    (evaluation curves, training episodes as dots)."""
    if not records:
        raise ValueError("no runs to record")
    out.parent.mkdir(parents=True, exist_ok=True)
    out.with_suffix(".json").write_text(json.dumps({"label": label, "note": note, "runs": records}, indent=1) + "\n")
    summary = []
    for rec in records:
        cfg, final, masked = rec["config"], rec["final"], rec["final_v_c_masked"]
        masked_text = "—" if masked is None else f"{masked['mean_return']:.1f} ± {masked['std_return']:.1f}"
        hit = rec.get("final_disturbed")
        disturbed_text = "—" if hit is None else (f"{hit['mean_return']:.1f} ± {hit['std_return']:.1f}, "
                                                   f"success {hit['success_rate']:.2f}, "
                                                   f"{hit['unstable_episodes']} diverged")
        summary.append(f"| {cfg['method']} | {cfg['seed']} | {rec['steps']} | {cfg['warmup_steps']} | "
                       f"{final['mean_return']:.1f} ± {final['std_return']:.1f} | {final['success_rate']:.2f} | "
                       f"{masked_text} | {disturbed_text} |")
    first = records[0]["config"]
    hit = records[0].get("final_disturbed")
    disturbance_text = "not run" if hit is None else f"magnitude U({hit['disturbance'][0]:g}, {hit['disturbance'][1]:g}) N"
    md = f"""# {label}

Scene `{first['scene']}`; per step the reward is at most 1, so a return is at most {first['max_episode_steps']}.
Final policy: deterministic (tanh of the means), {len(records[0]['final']['returns'])} episodes on fixed seeds;
"v_c masked": CLAS with its central latent action replaced by zeros (Fig. B.14's ablation); "disturbed": a
random force on the pot during steps 10-100 (Fig. 8.6), {disturbance_text}.

| method | seed | steps | warm-up | final return | final success | v_c masked | disturbed |
|---|---|---|---|---|---|---|---|
""" + "\n".join(summary) + "\n"
    for rec in records:
        cfg = rec["config"]
        rows = "\n".join(f"| {e['steps']} | {e['mean_return']:.1f} ± {e['std_return']:.1f} | {e['success_rate']:.2f} |"
                         for e in rec["evaluations"])
        md += f"""
## {cfg['method']}, seed {cfg['seed']}

{rec['steps']} steps ({rec['episodes']} episodes), batch {cfg['batch_size']}, width {cfg['model']['hidden_dim']};
{rec['model_updates']} ELBO and {rec['sac_updates']} SAC updates. Evaluations during training:

| steps | return (mean ± std) | success |
|---|---|---|
{rows}
"""
    if note:
        md += f"\n{note}\n"
    out.with_suffix(".md").write_text(md)
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6.5, 3.8))
    for k, rec in enumerate(records):
        colour = f"C{k}"
        name = f"{rec['config']['method']} s{rec['config']['seed']}"
        train = rec["training_episodes"]
        ax.plot([e["steps"] for e in train], [e["return"] for e in train], ".", color=colour, alpha=0.3)
        if rec["evaluations"]:
            steps = np.array([e["steps"] for e in rec["evaluations"]])
            mean = np.array([e["mean_return"] for e in rec["evaluations"]])
            std = np.array([e["std_return"] for e in rec["evaluations"]])
            ax.plot(steps, mean, "-o", color=colour, ms=3, label=f"{name}: evaluation")
            ax.fill_between(steps, mean - std, mean + std, color=colour, alpha=0.12)
    ax.axvline(first["warmup_steps"], color="grey", ls="--", lw=1, label="end of warm-up")
    ax.set_xlabel("environment steps")
    ax.set_ylabel("episode return (dots: training episodes)")
    ax.set_title("\n".join(textwrap.wrap(label, 80)), fontsize=8)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out.with_suffix(".png"), dpi=120)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="clas_report", description=__doc__.split("\n\n")[0])
    p.add_argument("--run-dir", type=Path, nargs="+", required=True, help="one or several runs")
    p.add_argument("--out", type=Path, required=True, help="path without suffix")
    p.add_argument("--label", required=True)
    p.add_argument("--episodes", type=int, default=5, help="evaluation episodes of the final policy")
    p.add_argument("--note", default="", help="a paragraph added to the record (how the run went)")
    p.add_argument("--disturbance", type=float, nargs=2, metavar=("LOW", "HIGH"), default=None,
                   help="also evaluate with Fig. 8.6's random force on the pot, magnitude in [LOW, HIGH] N")
    a = p.parse_args(argv)
    setup_torch(1)
    disturbance = None if a.disturbance is None else (a.disturbance[0], a.disturbance[1])
    write([record(run, a.episodes, disturbance) for run in a.run_dir], a.out, a.label, a.note)
    print(a.out.with_suffix(".md").read_text())
    return 0


if __name__ == "__main__":
    sys.exit(main())
