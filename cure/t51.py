"""Table 5.1: vanilla sac_ae against sac_ae after an RAE pretraining on random-policy data and on CuRe-only data.

    cure_t51 --task reacher_easy --seeds 0 1 2 --preset reduced --pretrain-steps 20000 --steps 20000 \
        --eval-every 2000 --runs runs/cure/t51 --out cure/results/table5_1

per seed, first the two pretraining runs (each one cure.train command and one run of the sweep runner on
Ray, resumable with its replay), for --pretrain-steps env steps each:

- ``pretrain_random``: ``--algo random_srl``: uniform random actions, and the SRL model trained on them;
- ``pretrain_cure``: ``--algo curious_srl``: the curious policy alone acts and learns on r_c, and the SRL
  model with it ("a policy trained with CuRe only, without any task reward");

then three sac_ae runs of --steps env steps: ``vanilla`` from scratch, and ``random_pretraining`` and
``cure_pretraining``, whose encoder ϕ and SRL model θ start from the pretraining run's final ones (the
driver copies them into the run's directory as ``init_srl.pt``; the run's configuration records their
SHA-256). Every run of a seed has the same seed; the three sac_ae runs of a seed differ in their
starting ϕ and θ only. The table compares the task policy's evaluations as cure_r2 does: final
return and area under the curve at the last evaluation every sac_ae run has reached, per seed and
as mean ± std, beside the thesis's Table 5.1 row of the task.
"""
from __future__ import annotations

import argparse
import json
import shlex
import sys
from pathlib import Path

import torch

from cure.config import PRESETS
from cure.r1 import train_study, trained, training_options
from cure import r2
from cure.r2 import common_budget, read_curve, summarise
from cure.train import MODEL, read_pretrained_srl

# The pretraining runs of a seed: run directory name -> cure.train --algo.
PRETRAINING = {"pretrain_random": "random_srl", "pretrain_cure": "curious_srl"}
# The sac_ae runs of a seed: method (its run directory's name) -> the pretraining run it starts from.
METHODS = {"vanilla": None, "random_pretraining": "pretrain_random", "cure_pretraining": "pretrain_cure"}
INIT_SRL = "init_srl.pt"

# Table 5.1 of the thesis (episode reward, mean ± std; its task names beside ours).
THESIS = {
    "cartpole_swingup": {"vanilla": (833, 27), "random_pretraining": (784, 12), "cure_pretraining": (846, 25)},
    "ball_in_cup_catch": {"vanilla": (953, 4), "random_pretraining": (955, 10), "cure_pretraining": (504, 187)},
    "finger_spin": {"vanilla": (820, 144), "random_pretraining": (975, 3), "cure_pretraining": (981, 7)},
    "reacher_easy": {"vanilla": (714, 113), "random_pretraining": (615, 129), "cure_pretraining": (804, 52)},
    "reacher_hard": {"vanilla": (169, 179), "random_pretraining": (84, 33), "cure_pretraining": (431, 40)},
    "finger_turn_easy": {"vanilla": (229, 135), "random_pretraining": (256, 40), "cure_pretraining": (402, 58)},
}


def _spec(a: argparse.Namespace, seed: int, name: str, algo: str, steps: int, extra: tuple[str, ...] = ()):
    from policy_node.sweep import RunSpec

    return RunSpec(name=f"{a.task}/seed{seed}/{name}", steps=steps, trainer="cure", num_cpus=a.cpus_per_run,
                   num_gpus=a.gpus_per_run,
                   train=("cure.train", "--algo", algo, "--srl", a.srl, "--task", a.task, "--preset", a.preset,
                          "--seed", str(seed), *extra, *training_options(a), "--device", a.device,
                          "--threads", str(max(1, int(a.cpus_per_run))), "--no-progress", "--run-dir", "{run}"))


def pretraining_specs(a: argparse.Namespace) -> list:
    return [_spec(a, seed, name, algo, a.pretrain_steps) for seed in a.seeds for name, algo in PRETRAINING.items()]


def sac_ae_specs(a: argparse.Namespace, seeds: list[int]) -> list:
    return [_spec(a, seed, method, "sac_ae", a.steps, () if source is None else ("--init-srl", "{run}/" + INIT_SRL))
            for seed in seeds for method, source in METHODS.items()]


def place_pretrained(a: argparse.Namespace, seed: int) -> bool:
    """Copy each finished pretraining run's ϕ and θ of ``seed`` into its sac_ae run's directory (once: a
    copy there stays, and the run's configuration pins its hash). False: a pretraining run is not done."""
    root = a.runs / a.task / f"seed{seed}"
    if not all(trained(root / name, a.pretrain_steps) for name in PRETRAINING):
        return False
    for method, source in METHODS.items():
        target = root / method / INIT_SRL
        if source is not None and not target.is_file():
            state, _ = read_pretrained_srl(root / source / MODEL)
            target.parent.mkdir(parents=True, exist_ok=True)
            torch.save({**state, "source": str(root / source / MODEL)}, target.with_suffix(".tmp"))
            target.with_suffix(".tmp").replace(target)
    return True


def final_srl_loss(run: Path) -> float | None:
    """The SRL loss of a pretraining run's last evaluation (its newest replay frames, its final model)."""
    path = run / "evaluations.json"
    if not path.is_file():
        return None
    evals = [e for e in json.loads(path.read_text()) if "srl_loss" in e]
    return float(evals[-1]["srl_loss"]) if evals else None


def run_study(p: argparse.ArgumentParser, a: argparse.Namespace, command: str) -> int:
    from policy_node.sweep import read_record

    if a.steps < 1 or a.pretrain_steps < 1:
        p.error("--steps and --pretrain-steps must be at least 1")
    failed = any(r.status == "failed" for r in train_study(p, a, pretraining_specs(a)).values())
    ready = [seed for seed in a.seeds if place_pretrained(a, seed)]
    if ready:
        failed |= any(r.status == "failed" for r in train_study(p, a, sac_ae_specs(a, ready)).values())
    curves: dict[str, dict[int, list]] = {m: {} for m in METHODS}
    runs: dict[str, dict] = {}
    for seed in a.seeds:
        root = a.runs / a.task / f"seed{seed}"
        for name in (*PRETRAINING, *METHODS):
            run, steps = root / name, a.pretrain_steps if name in PRETRAINING else a.steps
            record = read_record(run)
            runs[f"{name}/seed{seed}"] = {
                "dir": str(run), "finished": trained(run, steps), "status": record.get("status", ""),
                "error": (record.get("error", "").strip().splitlines() or [""])[-1]}
            if name in PRETRAINING:
                runs[f"{name}/seed{seed}"]["final_srl_loss"] = final_srl_loss(run)
            elif seed in ready:
                curves[name][seed] = read_curve(run)
                runs[f"{name}/seed{seed}"]["evaluated_env_steps"] = curves[name][seed][-1][0] if curves[name][seed] else 0
    flat = {f"{m}/seed{s}": c for m, seeds in curves.items() for s, c in seeds.items()}
    budget = common_budget(flat)
    if budget is None:
        print("cure_t51: some sac_ae run has no evaluation yet (or no seed's pretraining finished); nothing to "
              "compare", file=sys.stderr)
        return 1
    preset = PRESETS[a.preset]
    study = {"command": command, "task": a.task, "preset": a.preset, "srl": a.srl, "steps": a.steps,
             "pretrain_steps": a.pretrain_steps, "seeds": a.seeds, "compared_seeds": ready,
             "eval_every": a.eval_every if a.eval_every is not None else preset.eval_every_env_steps,
             "eval_episodes": preset.eval_episodes, "common_budget": budget, "runs": runs,
             "thesis": THESIS.get(a.task),
             "curves": {m: {str(s): c for s, c in seeds.items()} for m, seeds in curves.items()},
             "summary": {m: {**v, "seeds": {str(s): r for s, r in v["seeds"].items()}}
                         for m, v in summarise(curves, budget).items()}}
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.with_suffix(".json").write_text(json.dumps(study, indent=1) + "\n")
    a.out.with_suffix(".md").write_text(markdown(study))
    r2.write_csv(study, a.out.with_suffix(".csv"))
    plot(study, a.out.with_suffix(".png"))
    print(markdown(study))
    return 1 if failed else 0


def markdown(study: dict) -> str:
    s, thesis = study["summary"], study["thesis"] or {}
    lines = ["# Table 5.1: sac_ae with and without an RAE pretraining", "",
             f"Task {study['task']}, preset {study['preset']}, SRL model {study['srl']}; pretraining "
             f"{study['pretrain_steps']} env steps (random policy, or the curious policy alone with no task "
             f"reward), then sac_ae for {study['steps']}; seeds {', '.join(map(str, study['compared_seeds']))}. "
             f"Every {study['eval_every']} env steps the task policy's mean action is evaluated over "
             f"{study['eval_episodes']} episodes. Compared at **{study['common_budget']} env steps** of sac_ae, "
             "the last evaluation every sac_ae run has reached. Final: the evaluation return there; AUC: the "
             "area under the evaluation curve up to there divided by its span. `mean ± std` over the seeds "
             "(ddof 0).", "", "Regenerate: `" + study["command"] + "`", "",
             "| method | final return, per seed | final, mean ± std | AUC, mean ± std | thesis (Table 5.1) |",
             "|---|---|---|---|---|"]
    for method, v in s.items():
        per_seed = ", ".join(f"{r['final_return']:.1f}" for r in v["seeds"].values())
        ref = thesis.get(method)
        lines.append(f"| {method} | {per_seed} | {v['final_return']['mean']:.1f} ± {v['final_return']['std']:.1f} | "
                     f"{v['auc_mean_return']['mean']:.1f} ± {v['auc_mean_return']['std']:.1f} | "
                     f"{f'{ref[0]} ± {ref[1]}' if ref else '—'} |")
    lines += ["", "The thesis's column is its final episode reward after its own (unstated) training length, with a "
              "half-million-step pretraining.", "", "## Runs", ""]
    for key, r in study["runs"].items():
        state = "finished" if r["finished"] else (f"failed: {r['error']}" if r["status"] == "failed" else "not finished")
        extra = (f", final SRL loss {r['final_srl_loss']:.5g}" if r.get("final_srl_loss") is not None else "")
        if "evaluated_env_steps" in r:
            extra += f", evaluated up to {r['evaluated_env_steps']} env steps"
        lines.append(f"- {key}: {state}{extra}")
    lines.append("")
    return "\n".join(lines)


def plot(study: dict, path: Path) -> None:
    r2.plot(study, path, colors=("tab:gray", "tab:blue", "tab:red"),
            xlabel="sac_ae environment steps (after the pretraining)",
            title=f"{study['task']}, preset {study['preset']}, pretraining {study['pretrain_steps']} env steps")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="cure_t51", description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    r2.add_study_arguments(p, Path("runs/cure/t51"),
                           "runs root: <runs>/<task>/seed<k>/{pretrain_random,pretrain_cure,vanilla,...}",
                           srl_help="the thesis's Table 5.1 pretrains the RAE")
    p.add_argument("--pretrain-steps", type=int, default=500_000,
                   help='env steps of each pretraining run (the thesis: "half a million steps")')
    a = p.parse_args(argv)
    a.steps = a.steps if a.steps is not None else PRESETS[a.preset].total_env_steps
    return run_study(p, a, "python -m cure.t51 " + shlex.join(sys.argv[1:] if argv is None else argv))


if __name__ == "__main__":
    sys.exit(main())
