"""Experiment R1 (Table A.2 / Fig. 5.2): the per-step SRL error met by a random, a sac_ae and a CuRe-only policy.

The study (its training runs on Ray through policy_node.sweep, on this machine or a cluster):

    cure_r1 --tasks reacher_easy cartpole_swingup --seeds 0 1 2 --preset reduced --steps 3000 \
        --init-samples 250 --eval-every 3000 --runs runs/cure/r1 --out cure/results/r1_study

trains, per task and seed, a sac_ae run and a cure run with --p-c 1 (the curious policy alone acts,
"a CuRe-based curious policy that maximizes the SRL error without a task reward"), each one cure.train
command and one sweep run (resumable from its checkpoint with the replay; a finished run is not trained
again), then scores each pair on the driver and writes OUT.{md,csv,json,png}: per-seed rows and
mean ± std over the seeds.

One pair of finished runs of one task, without a sweep:

    cure_r1 --sac-ae-run DIR --cure-run DIR --out cure/results/table_a2

Each policy drives 10 episodes from the same initial states (one env seed); every observation it
reaches is scored with the per-sample SRL loss of each run's final SRL model, so the three policies
are compared under the same model, twice: under the sac_ae run's model and under the CuRe run's.
Writes OUT.json and OUT.md (and OUT.png with matplotlib).
"""
from __future__ import annotations

import argparse
import csv
import json
import shlex
import sys
from pathlib import Path
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np
import torch

from cure.config import ACTION_REPEAT, PRESETS, SRL_MODELS, CureConfig
from cure.envs import PixelEnv
from cure.learner import Learner
from cure.train import CHECKPOINT, MODEL, build_config, build_parser, read_pretrained_srl, setup_torch

if TYPE_CHECKING:
    from policy_node.sweep import RunSpec

POLICIES = ("random", "sac_ae", "cure")
STATS = ("min", "mean", "max")
# The six tasks of Table A.2, in its order.
TABLE_A2_TASKS = ("reacher_easy", "ball_in_cup_catch", "cartpole_swingup", "finger_spin", "finger_turn_easy",
                  "reacher_hard")
# The two runs of a pair: the sac_ae baseline and the CuRe-only run (p_c = 1).
RUNS = {"sac_ae": ("sac_ae", ()), "cure": ("cure_pc1", ("--p-c", "1"))}
ANALYSIS = "r1.json"  # a pair's scores, cached beside its two runs


def load_run(run_dir: Path) -> tuple[CureConfig, Learner, dict]:
    """A run's final networks: its checkpoint (the latest state) or, once a sweep dropped that with
    the replay, its model.pt; and the saved counters."""
    path = run_dir / CHECKPOINT if (run_dir / CHECKPOINT).is_file() else run_dir / MODEL
    state = torch.load(path, map_location="cpu", weights_only=False)
    config = CureConfig(**{**state["config"], "device": "cpu"})
    env = PixelEnv(config, seed=0)
    learner = Learner(config, env.obs_shape, env.action_dim)
    learner.load_state_dict(state["learner"])
    return config, learner, state


def load_learner(run_dir: Path) -> tuple[CureConfig, Learner]:
    config, learner, _ = load_run(run_dir)
    return config, learner


def rollout_observations(config: CureConfig, policy: Callable[[np.ndarray, np.random.Generator, PixelEnv], np.ndarray],
                         episodes: int, seed: int) -> list[np.ndarray]:
    """Per episode, the observations (uint8, stacked) the policy reaches after each of its actions."""
    env, rng = PixelEnv(config, seed=seed), np.random.default_rng(seed)
    out = []
    for _ in range(episodes):
        obs, done, reached = env.reset(), False, []
        while not done:
            action = policy(obs, rng, env)
            obs, _, done = env.step(action)
            reached.append(obs)
        out.append(np.stack(reached))
    return out


def srl_errors(learner: Learner, observations: list[np.ndarray], batch: int = 250) -> np.ndarray:
    errors = []
    with torch.no_grad():
        for episode in observations:
            for i in range(0, len(episode), batch):
                obs = torch.as_tensor(episode[i:i + batch])
                errors.append(learner.srl.per_sample_loss(learner.encoder, learner.target_encoder, obs).numpy())
    return np.concatenate(errors)


class PairError(ValueError):
    """Two runs that do not make an R1 pair."""


def analyse(sac_ae_run: Path, cure_run: Path, episodes: int, rollout_seed: int) -> dict:
    """R1 on one pair: the three policies' rollouts from the same initial states, each observation
    scored under both runs' final SRL models (min / mean / max per step)."""
    sac_config, sac, sac_state = load_run(sac_ae_run)
    cure_config, cure, cure_state = load_run(cure_run)
    if sac_config.algo != "sac_ae" or cure_config.algo != "cure" or cure_config.p_curious != 1.0:
        raise PairError("--sac-ae-run must be an algo sac_ae run, --cure-run an algo cure run with p_c 1")
    free = {"algo": "cure", "p_curious": 1.0, "seed": 0, "total_env_steps": 0, "checkpoint_every_episodes": 1,
            "eval_every_env_steps": 0, "eval_episodes": 0}
    if sac_config.replace(**free) != cure_config.replace(**free):
        raise PairError("the two runs must differ only in algo, p_c, seed, budget, evaluation and checkpoint settings")
    policies = {
        "random": lambda obs, rng, env: rng.uniform(env.action_low, env.action_high).astype(np.float32),
        "sac_ae": lambda obs, rng, env: sac.act(obs, curious=False, sample=False),
        "cure": lambda obs, rng, env: cure.act(obs, curious=True, sample=False),
    }
    observations = {name: rollout_observations(sac_config, policy, episodes, rollout_seed)
                    for name, policy in policies.items()}
    result: dict = {"task": sac_config.task, "episodes": episodes, "rollout_seed": rollout_seed,
                    "steps_per_episode": int(len(observations["random"][0])),
                    "runs": {}, "srl_models": {}}
    for key, run_dir, config, learner, state in (("sac_ae", sac_ae_run, sac_config, sac, sac_state),
                                                 ("cure", cure_run, cure_config, cure, cure_state)):
        result["runs"][key] = {"run_dir": str(run_dir), "env_steps": int(state["env_steps"]),
                               "updates": int(learner.updates), "seed": config.seed, "p_curious": config.p_curious,
                               "preset_image_size": config.image_size, "init_random_samples": config.init_random_samples}
        result["srl_models"][key] = {
            name: {"min": float(e.min()), "mean": float(e.mean()), "max": float(e.max())}
            for name, e in ((n, srl_errors(learner, obs)) for n, obs in observations.items())}
    return result


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="cure_r1", description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter,
                                epilog="The study: --tasks/--seeds (and the training options). One pair: "
                                       "--sac-ae-run and --cure-run.")
    pair = p.add_argument_group("one pair of finished runs")
    pair.add_argument("--sac-ae-run", type=Path)
    pair.add_argument("--cure-run", type=Path)
    study = p.add_argument_group("the study (its runs on Ray)")
    study.add_argument("--tasks", nargs="+", choices=sorted(ACTION_REPEAT), default=None,
                       help=f"default: Table A.2's six ({' '.join(TABLE_A2_TASKS)})")
    study.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2], help="training seeds")
    study.add_argument("--preset", choices=sorted(PRESETS), default="thesis")
    study.add_argument("--srl", choices=SRL_MODELS, default="rae")
    study.add_argument("--steps", type=int, default=None,
                       help="environment steps of each run (default: the preset's, 500 000 at thesis and reduced)")
    study.add_argument("--init-samples", type=int, default=None, help="random-action transitions before training")
    study.add_argument("--eval-every", type=int, default=None, help="environment steps between evaluations")
    study.add_argument("--checkpoint-every", type=int, default=None,
                       help="episodes between a run's checkpoints (what a killed run resumes from)")
    study.add_argument("--device", default="cpu", help="cpu or cuda (with --gpus-per-run > 0)")
    study.add_argument("--runs", type=Path, default=Path("runs/cure/r1"),
                       help="runs root: <runs>/<task>/seed<k>/{sac_ae,cure_pc1}")
    study.add_argument("--no-train", action="store_true", help="only score the pairs whose two runs finished")
    from policy_node.sweep import add_arguments
    add_arguments(study)
    p.add_argument("--episodes", type=int, default=10, help="rollouts of each policy")
    p.add_argument("--rollout-seed", "--seed", dest="rollout_seed", type=int, default=12345,
                   help="env seed of the rollouts (the same for each policy)")
    p.add_argument("--out", type=Path, required=True, help="output path without suffix")
    a = p.parse_args(argv)
    command = "python -m cure.r1 " + shlex.join(sys.argv[1:] if argv is None else argv)
    if (a.sac_ae_run is None) != (a.cure_run is None):
        p.error("one pair needs both --sac-ae-run and --cure-run")
    if a.sac_ae_run is None:
        return run_study(p, a, command)
    if a.tasks is not None or a.no_train:
        p.error("--tasks/--no-train are the study's; --sac-ae-run/--cure-run score one pair")
    setup_torch(1)
    try:
        result = analyse(a.sac_ae_run, a.cure_run, a.episodes, a.rollout_seed)
    except PairError as e:
        p.error(str(e))
    result["command"] = command
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.with_suffix(".json").write_text(json.dumps(result, indent=1) + "\n")
    a.out.with_suffix(".md").write_text(markdown(result))
    plot(result, a.out.with_suffix(".png"))
    print(markdown(result))
    return 0


def markdown(result: dict) -> str:
    lines = [f"# R1: per-step SRL error on {result['task']} ({result['episodes']} episodes per policy, "
             f"{result['steps_per_episode']} agent steps each)", "",
             "Regenerate: `" + result["command"] + "`", ""]
    for key, run in result["runs"].items():
        p_c = f", p_c {run['p_curious']}" if key == "cure" else ""
        lines.append(f"- {key} run: `{run['run_dir']}`, {run['env_steps']} env steps, {run['updates']} updates, "
                     f"seed {run['seed']}, {run['init_random_samples']} random samples first{p_c}")
    lines.append("")
    for key, table in result["srl_models"].items():
        lines += [f"## Under the SRL model (RAE) of the {key} run", "",
                  "| | " + " | ".join(POLICIES) + " |", "|---|" + "---|" * len(POLICIES)]
        for stat in ("min", "mean", "max"):
            lines.append(f"| {stat} | " + " | ".join(f"{table[p][stat]:.5f}" for p in POLICIES) + " |")
        lines.append("")
    return "\n".join(lines)


def plot(result: dict, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, len(result["srl_models"]), figsize=(8, 3.2))
    for ax, (key, table) in zip(np.atleast_1d(axes), result["srl_models"].items()):
        means = [table[p]["mean"] for p in POLICIES]
        err = [[table[p]["mean"] - table[p]["min"] for p in POLICIES],
               [table[p]["max"] - table[p]["mean"] for p in POLICIES]]
        ax.bar(POLICIES, means, yerr=err, capsize=4, color=["0.6", "tab:blue", "tab:red"])
        ax.set_yscale("log")
        ax.set_title(f"SRL model of the {key} run", fontsize=9)
        ax.set_ylabel("per-step SRL error")
    fig.suptitle(f"{result['task']}: mean per step, bars min-max", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


# The study ----------------------------------------------------------------------------------------

def study_specs(a: argparse.Namespace) -> list:
    """One sweep run (policy_node.sweep.RunSpec) per cure.train run of the study: per task and seed a
    sac_ae run and a CuRe-only run (p_c = 1), each with the study's resources."""
    from policy_node.sweep import RunSpec

    options = training_options(a)
    threads = str(max(1, int(a.cpus_per_run)))
    return [RunSpec(name=f"{task}/seed{seed}/{name}", steps=a.steps, trainer="cure", num_cpus=a.cpus_per_run,
                    num_gpus=a.gpus_per_run,
                    train=("cure.train", "--algo", "sac_ae" if key == "sac_ae" else "cure", "--srl", a.srl,
                           "--task", task, "--preset", a.preset, "--seed", str(seed), *extra, *options,
                           "--device", a.device, "--threads", threads, "--no-progress", "--run-dir", "{run}"))
            for task in a.tasks for seed in a.seeds for key, (name, extra) in RUNS.items()]


def training_options(a: argparse.Namespace) -> list[str]:
    """The cure.train options a study passes on to every run (those the user gave)."""
    options: list[str] = []
    for flag, value in (("--init-samples", a.init_samples), ("--eval-every", a.eval_every),
                        ("--checkpoint-every", a.checkpoint_every)):
        options += [] if value is None else [flag, str(value)]
    return options


def spec_config(spec: RunSpec, run: Path | None = None) -> CureConfig:
    """The configuration cure.train builds from a run's command (with the budget the sweep adds) in the
    run directory ``run`` (which ``{run}`` stands for; an ``--init-srl`` file there is read for its hash)."""
    args = build_parser().parse_args([*spec.train[1:], "--steps", str(spec.steps)])
    if args.init_srl is not None:
        path = Path(str(args.init_srl).replace("{run}", str(run)))
        args.init_srl_sha256 = read_pretrained_srl(path)[1] if path.is_file() else "missing"
    return build_config(args)


def trained(run: Path, steps: int) -> bool:
    """A run whose training of ``steps`` env steps finished (by a sweep or by hand): model.pt and its
    train.json."""
    record = run / "train.json"
    return (run / MODEL).is_file() and record.is_file() and json.loads(record.read_text())["env_steps"] >= steps


def unusable(run: Path, expected: CureConfig, steps: int) -> str | None:
    """Why the study cannot use what ``run`` already holds (None: it can, or it holds nothing)."""
    path = run / "config.json"
    if not path.is_file():
        return None
    free = {"total_env_steps": 0, "device": "cpu"}
    try:
        same = CureConfig(**json.loads(path.read_text())).replace(**free) == expected.replace(**free)
    except (TypeError, ValueError) as e:
        return f"{run}: unreadable config.json ({e}); use another --runs"
    if not same:
        return f"{run} holds a run of other settings than this study's; use another --runs"
    if (run / MODEL).is_file() and not (run / CHECKPOINT).is_file() and not trained(run, steps):
        return (f"{run} finished with fewer than --steps {steps} env steps and its checkpoint (with the replay) "
                "was dropped, so it cannot be continued; use another --runs or its own --steps")
    return None


def _why(run: Path, steps: int) -> str:
    from policy_node.sweep import read_record

    record = read_record(run)
    if record.get("status") == "failed":
        lines = record.get("error", "").strip().splitlines()
        return "failed: " + (lines[-1] if lines else "?")
    if (run / MODEL).is_file() and (run / "train.json").is_file():
        return f"trained for {json.loads((run / 'train.json').read_text())['env_steps']} of {steps} env steps"
    return "unfinished" if (run / CHECKPOINT).is_file() else "not trained"


def scored_pair(runs: dict[str, Path], episodes: int, rollout_seed: int) -> dict:
    """:func:`analyse` of a pair, cached in its ANALYSIS file (recomputed when a model is newer)."""
    cache = runs["sac_ae"].parent / ANALYSIS
    if cache.is_file():
        cached = json.loads(cache.read_text())
        if (cached["episodes"], cached["rollout_seed"]) == (episodes, rollout_seed) and all(
                cache.stat().st_mtime >= (run / MODEL).stat().st_mtime for run in runs.values()):
            return cached
    result = analyse(runs["sac_ae"], runs["cure"], episodes, rollout_seed)
    cache.write_text(json.dumps(result, indent=1) + "\n")
    return result


def summarise(pairs: dict[str, dict], tasks: list[str]) -> dict:
    """Per task, SRL model, policy and statistic: mean and std over the seeds (numpy's std, ddof 0)."""
    out: dict = {}
    for task in tasks:
        runs = [r for r in pairs.values() if r["task"] == task]
        if not runs:
            continue
        out[task] = {model: {policy: {} for policy in POLICIES} for model in RUNS}
        for model in RUNS:
            for policy in POLICIES:
                for stat in STATS:
                    values = [r["srl_models"][model][policy][stat] for r in runs]
                    out[task][model][policy][stat] = {"mean": float(np.mean(values)), "std": float(np.std(values)),
                                                      "seeds": len(values)}
    return out


def train_study(p: argparse.ArgumentParser, a: argparse.Namespace, specs: list) -> dict:
    """The training half of a CuRe study (R1, R2): refuse run directories the study cannot use, then
    train on Ray every run not trained to its budget (``--no-train``: none); the sweep's results."""
    from policy_node.sweep import Sweep, summary

    if a.device.startswith("cuda") and a.gpus_per_run <= 0:
        p.error("--device cuda needs --gpus-per-run > 0 (a run sees the GPUs that Ray reserves for it)")
    for spec in specs:
        problem = unusable(a.runs / spec.name, spec_config(spec, a.runs / spec.name), spec.steps)
        if problem:
            p.error(problem)
    if a.no_train:
        return {}
    # Runs trained before (by hand or by an earlier sweep) are kept as they are.
    todo = [s for s in specs if not trained(a.runs / s.name, s.steps)]
    try:
        results = Sweep(todo, a.runs, address=a.ray_address, num_cpus=a.num_cpus).run()
    except ValueError as e:
        p.error(str(e))
    print(summary(results), file=sys.stderr)
    return results


def run_study(p: argparse.ArgumentParser, a: argparse.Namespace, command: str) -> int:
    """Train the study's runs that did not finish on Ray, score every finished pair on the driver,
    write OUT.{md,csv,json,png}. Exit status 1 when a run failed or no pair finished."""

    a.tasks = a.tasks or list(TABLE_A2_TASKS)
    a.steps = a.steps if a.steps is not None else PRESETS[a.preset].total_env_steps
    if a.steps < 1 or a.episodes < 1:
        p.error("--steps and --episodes must be at least 1")
    results = train_study(p, a, study_specs(a))
    setup_torch(1)
    pairs, missing = {}, {}
    for task in a.tasks:
        for seed in a.seeds:
            key = f"{task}/seed{seed}"
            runs = {k: a.runs / key / name for k, (name, _) in RUNS.items()}
            not_done = [f"{key}/{run.name} ({_why(run, a.steps)})" for run in runs.values() if not trained(run, a.steps)]
            if not_done:
                missing[key] = not_done
            else:
                pairs[key] = scored_pair(runs, a.episodes, a.rollout_seed)
    failed = any(r.status == "failed" for r in results.values())
    if not pairs:
        print("cure_r1: no pair of runs finished; nothing to score", file=sys.stderr)
        return 1
    study = {"command": command, "preset": a.preset, "srl": a.srl, "steps": a.steps, "episodes": a.episodes,
             "rollout_seed": a.rollout_seed, "tasks": a.tasks, "seeds": a.seeds, "pairs": pairs,
             "summary": summarise(pairs, a.tasks), "missing": missing}
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.with_suffix(".json").write_text(json.dumps(study, indent=1) + "\n")
    a.out.with_suffix(".md").write_text(study_markdown(study))
    write_csv(study, a.out.with_suffix(".csv"))
    study_plot(study, a.out.with_suffix(".png"))
    print(study_markdown(study))
    return 1 if failed else 0


def _cell(stats: dict) -> str:
    return " / ".join(f"{stats[s]:.5f}" for s in STATS)


def study_markdown(study: dict) -> str:
    seeds = ", ".join(map(str, study["seeds"]))
    lines = ["# R1: per-step SRL error met by a random, a sac_ae and a CuRe-only policy (Table A.2)", "",
             f"Preset {study['preset']}, {study['steps']} environment steps a run, SRL model {study['srl']}, "
             f"seeds {seeds}. Per seed, each policy drives {study['episodes']} episodes from the same initial "
             f"states (rollout seed {study['rollout_seed']}): uniform random actions, the sac_ae run's task "
             "policy and the p_c = 1 run's curious policy (mean actions); every observation reached is scored "
             "with the per-sample SRL loss of the final model of each run of that seed's pair. Cells: "
             "min / mean / max per step; `mean ± std`: over the seeds of the table.", "",
             "Regenerate: `" + study["command"] + "`", ""]
    for task, models in study["summary"].items():
        pairs = {k: r for k, r in study["pairs"].items() if r["task"] == task}
        lines += [f"## {task}", "", "| SRL model | seed | " + " | ".join(POLICIES) + " |", "|---|---|" + "---|" * len(POLICIES)]
        for model, table in models.items():
            for r in pairs.values():
                lines.append(f"| {model} run's | {r['runs']['sac_ae']['seed']} | "
                             + " | ".join(_cell(r["srl_models"][model][p]) for p in POLICIES) + " |")
            n = table[POLICIES[0]]["mean"]["seeds"]
            lines.append(f"| {model} run's | mean ± std ({n} seeds) | " + " | ".join(
                " / ".join(f"{table[p][s]['mean']:.5f} ± {table[p][s]['std']:.5f}" for s in STATS)
                for p in POLICIES) + " |")
        lines += ["", "Runs: " + "; ".join(
            f"seed {r['runs']['sac_ae']['seed']}: " + ", ".join(
                f"{k} {run['env_steps']} env steps ({run['updates']} updates)" for k, run in r["runs"].items())
            for r in pairs.values()), ""]
    if study["missing"]:
        lines += ["## Not in the table", ""] + [f"- {key}: {', '.join(runs)}" for key, runs in study["missing"].items()]
        lines.append("")
    return "\n".join(lines)


def write_csv(study: dict, path: Path) -> None:
    """Per-seed rows: task, SRL model (whose run's), seed, policy, min / mean / max per step."""
    with open(path, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["task", "srl_model", "seed", "policy", "min", "mean", "max", "env_steps", "updates"])
        for r in study["pairs"].values():
            for model in RUNS:
                run = r["runs"][model]
                for policy in POLICIES:
                    writer.writerow([r["task"], model, r["runs"]["sac_ae"]["seed"], policy,
                                     *(f"{r['srl_models'][model][policy][s]:.8g}" for s in STATS),
                                     run["env_steps"], run["updates"]])


def study_plot(study: dict, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    tasks = list(study["summary"])
    fig, axes = plt.subplots(len(tasks), len(RUNS), figsize=(8, 3.0 * len(tasks)), squeeze=False)
    for row, task in zip(axes, tasks):
        for ax, (model, table) in zip(row, study["summary"][task].items()):
            ax.bar(POLICIES, [table[p]["mean"]["mean"] for p in POLICIES],
                   yerr=[table[p]["mean"]["std"] for p in POLICIES], capsize=4, color=["0.6", "tab:blue", "tab:red"])
            ax.set_yscale("log")
            ax.set_title(f"{task}: SRL model of the {model} run", fontsize=9)
            ax.set_ylabel("per-step SRL error")
    fig.suptitle("mean per step, mean ± std over the seeds", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    sys.exit(main())
