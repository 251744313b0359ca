"""Commands ``obstacle_train``, ``obstacle_eval``, ``obstacle_report`` and ``obstacle_study`` (thesis chapter 7)."""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from sim_bridge.obstacles import KINDS, LAYOUTS, MAX_OBSTACLES

RUNS = Path("runs/obstacle")
OBSTACLE_COUNTS = tuple(range(1, MAX_OBSTACLES + 1))


def run_name(mode: str, n_obstacles: int, layout: str, seed: int, shapes: tuple[str, ...] = KINDS) -> str:
    """A training run's folder: <mode>_o<obstacles>[_<layout>][_<shape>+<shape>]_s<seed>, the layout
    named off centred and the shapes when not all three (so the shipped layout's runs keep their names)."""
    parts = [mode, f"o{n_obstacles}", *([layout] if layout != "centred" else []),
             *(["+".join(k for k in KINDS if k in shapes)] if set(shapes) != set(KINDS) else []), f"s{seed}"]
    return "_".join(parts)


def train_main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="obstacle_train", description="usage: train a TD3 obstacle-avoidance "
                                "policy in the RMP action space (RPL: residual over the RMP baseline; VL: without it)")
    p.add_argument("--mode", choices=("RPL", "VL"), default="RPL")
    p.add_argument("--seeds", type=int, nargs="+", default=[0])
    p.add_argument("--steps", type=int, default=20_000, help="environment steps per run (60 Hz policy steps)")
    p.add_argument("--obstacles", type=int, choices=OBSTACLE_COUNTS, default=1)
    p.add_argument("--layout", choices=LAYOUTS, default="centred",
                   help="where the first obstacle sits (sim_bridge.obstacles); runs of another than centred are "
                        "named <mode>_o<obstacles>_<layout>_s<seed>")
    p.add_argument("--shapes", nargs="+", choices=KINDS, default=list(KINDS),
                   help="obstacle kinds drawn in training (two of them: the unseen-shape test, obstacle_eval --shapes)")
    p.add_argument("--encoder", default=None, help="beta-VAE checkpoint; 'fresh' = untrained; default: shipped")
    p.add_argument("--out", type=Path, default=RUNS)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--noise", type=float, nargs=2, default=None, metavar=("START", "END"),
                   help="exploration sigma at the start and the end (default 0.2 0.1; Table B.1: 0.5 0.3)")
    p.add_argument("--gaussian-only", action="store_true",
                   help="Gaussian exploration only, without temporally extended random actions")
    p.add_argument("--held-replace", action="store_true",
                   help="held random actions replace the actor's action (ez-greedy) instead of being added to it")
    p.add_argument("--held-release", type=float, default=0.0,
                   help="held random actions fade out over this fraction of their held length (default 0: stop at once)")
    p.add_argument("--n-step", type=int, default=None,
                   help="n-step returns in the critic's target (default 20; 1: TD3's one-step target)")
    p.add_argument("--eval-every", type=int, default=10_000, help="env steps between validation runs (0: none)")
    p.add_argument("--eval-episodes", type=int, default=10)
    p.add_argument("--checkpoint-every", type=int, default=10_000,
                   help="env steps between checkpoints with the replay buffer (0: none)")
    p.add_argument("--resume", action="store_true", help="continue each run from its last checkpoint (if any)")
    args = p.parse_args(argv)
    from policy_node.obstacle.training import EXPLORATION_NOISE, ObstacleTrainConfig, train
    for seed in args.seeds:
        config = ObstacleTrainConfig(mode=args.mode, seed=seed, total_steps=args.steps, n_obstacles=args.obstacles,
                                     obstacle_layout=args.layout, obstacle_shapes=tuple(args.shapes),
                                     encoder_weights=args.encoder, threads=args.threads,
                                     exploration_noise=tuple(args.noise or EXPLORATION_NOISE),
                                     eval_every=args.eval_every, eval_episodes=args.eval_episodes,
                                     held_actions=not args.gaussian_only, held_replace=args.held_replace,
                                     held_release=args.held_release, checkpoint_every=args.checkpoint_every,
                                     resume=args.resume,
                                     **({} if args.n_step is None else {"n_steps": args.n_step}))
        out = args.out / run_name(args.mode, args.obstacles, args.layout, seed, tuple(args.shapes))
        path = train(config, out, command=" ".join(["obstacle_train", *(argv if argv is not None else sys.argv[1:])]))
        print(f"saved {path}")
    return 0


def eval_main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="obstacle_eval", description="usage: evaluate obstacle-avoidance "
                                "policies (or the RMP baseline alone) on fixed held-out episodes")
    p.add_argument("runs", type=Path, nargs="*", help="run folders with model.zip and train.json")
    p.add_argument("--baseline", action="store_true", help="also evaluate the RMP baseline alone (a = 0)")
    p.add_argument("--episodes", type=int, default=20)
    p.add_argument("--obstacles", type=int, choices=OBSTACLE_COUNTS, default=1)
    p.add_argument("--layout", choices=LAYOUTS, default=None,
                   help="obstacle layout of the episodes (default: each policy's training layout; centred for --baseline)")
    p.add_argument("--shapes", nargs="+", choices=KINDS, default=None,
                   help="obstacle kinds of the episodes (default: each policy's training shapes; all for --baseline)")
    p.add_argument("--encoder", default=None)
    p.add_argument("--json", type=Path, default=None)
    p.add_argument("--checkpoint", default="model.zip",
                   help="policy file in each run folder: model.zip (final) or best_model.zip (best validation)")
    p.add_argument("--latent", nargs="+", choices=("real", "zero", "shuffled", "fresh"), default=["real"],
                   help="latent ablations, each on the same episodes: the encoder's (real), zeros, another "
                        "episode's latents (shuffled), an untrained encoder's (fresh)")
    args = p.parse_args(argv)
    from policy_node.obstacle.evaluation import evaluate_baseline, evaluate_run
    results = []
    if args.baseline:
        results.append(evaluate_baseline(args.episodes, args.obstacles, args.encoder, args.layout or "centred",
                                         tuple(args.shapes or KINDS)))
    for run in args.runs:
        results.extend(evaluate_run(run, args.episodes, args.obstacles, args.encoder, args.checkpoint,
                                    tuple(args.latent), args.layout, tuple(args.shapes) if args.shapes else None))
    for r in results:
        print(json.dumps({k: v for k, v in r.items() if k != "episodes"}))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(results, indent=2) + "\n")
    return 0


def ship_main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="obstacle_ship", description="copy a trained obstacle policy, the "
                                "encoder it was trained with and its evaluation into policy_node/obstacle/policies")
    p.add_argument("run", type=Path, help="run folder with model.zip and train.json")
    p.add_argument("--eval", type=Path, required=True, help="JSON written by obstacle_eval (with this run)")
    args = p.parse_args(argv)
    from policy_node.obstacle.store import ship
    print(f"shipped {ship(args.run, json.loads(args.eval.read_text()))}")
    return 0


def report_main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="obstacle_report", description="usage: training curves (PNG) and the "
                                "results table (markdown) of obstacle-avoidance runs")
    p.add_argument("runs", type=Path, nargs="+")
    p.add_argument("--eval", type=Path, default=None, help="JSON written by obstacle_eval")
    p.add_argument("--out", type=Path, default=Path("policy_node/obstacle/results"))
    args = p.parse_args(argv)
    from policy_node.obstacle.report import write_report
    for path in write_report(args.runs, args.out, args.eval):
        print(f"wrote {path}")
    return 0


def study_main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="obstacle_study", description="usage: the chapter-7 study on Ray: train "
                                "and evaluate every (mode, obstacles, seed) run that is not done, then write the "
                                "training curves and the table (per-seed rows, mean ± std) from the runs' records")
    p.add_argument("--modes", nargs="+", choices=("RPL", "VL"), default=["RPL", "VL"])
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    p.add_argument("--obstacles", type=int, nargs="+", choices=OBSTACLE_COUNTS, default=[1])
    p.add_argument("--layout", choices=LAYOUTS, default="centred", help="obstacle layout of training and evaluation")
    p.add_argument("--shapes", nargs="+", choices=KINDS, default=list(KINDS), help="obstacle kinds drawn in training")
    p.add_argument("--test-shapes", nargs="+", choices=KINDS, default=None,
                   help="obstacle kinds of the evaluation (default: the training's; the third: the unseen-shape test)")
    p.add_argument("--steps", type=int, default=20_000, help="environment steps per run (60 Hz policy steps)")
    p.add_argument("--episodes", type=int, default=20, help="held-out evaluation episodes per run")
    p.add_argument("--eval-every", type=int, default=10_000)
    p.add_argument("--checkpoint-every", type=int, default=10_000)
    p.add_argument("--encoder", default=None)
    p.add_argument("--runs", type=Path, default=RUNS,
                   help="runs root: <runs>/<run name> (obstacle_train's: <mode>_o<obstacles>[_<layout>][_<shapes>]_s<seed>)")
    p.add_argument("--out", type=Path, default=Path("policy_node/obstacle/results"))
    p.add_argument("--latent", nargs="+", choices=("real", "zero", "shuffled", "fresh"), default=["real", "zero"],
                   help="latent ablations of every final policy (obstacle_eval --latent); real comes first")
    from policy_node.sweep import add_arguments
    add_arguments(p)
    args = p.parse_args(argv)
    from policy_node.obstacle.report import write_report
    from policy_node.sweep import RunSpec, Sweep, read_record, summary

    encoder = ["--encoder", args.encoder] if args.encoder else []
    latents = ["real", *(m for m in args.latent if m != "real")]
    shapes = ["--shapes", *args.shapes] if set(args.shapes) != set(KINDS) else []
    test_shapes = ["--shapes", *args.test_shapes] if args.test_shapes else []

    def spec(mode: str, n: int, seed: int) -> RunSpec:
        return RunSpec(name=run_name(mode, n, args.layout, seed, tuple(args.shapes)), steps=args.steps, trainer="td3",
                       num_cpus=args.cpus_per_run, num_gpus=args.gpus_per_run,
                       train=("policy_node.obstacle.cli", "train", "--mode", mode, "--seeds", str(seed), "--obstacles",
                              str(n), "--layout", args.layout, *shapes, "--out", "{root}", "--eval-every",
                              str(args.eval_every), "--checkpoint-every", str(args.checkpoint_every), *encoder),
                       evaluate=("policy_node.obstacle.cli", "eval", "{run}", "--episodes", str(args.episodes),
                                 "--obstacles", str(n), *test_shapes, "--json", "{run}/eval.json", *encoder,
                                 "--latent", *latents))

    # Run seed-major, so that a study stopped part-way (a session's end) has every mode of its first seeds;
    # report mode-major.
    specs = [spec(mode, n, seed) for seed in args.seeds for n in args.obstacles for mode in args.modes]
    report_order = [run_name(mode, n, args.layout, seed, tuple(args.shapes))
                    for mode in args.modes for n in args.obstacles for seed in args.seeds]
    try:
        results = Sweep(specs, args.runs, address=args.ray_address, num_cpus=args.num_cpus).run()
    except ValueError as e:
        p.error(str(e))
    print(summary(results), file=sys.stderr)
    done = [args.runs / name for name in report_order if read_record(args.runs / name).get("status") == "done"]
    if not done:
        print("obstacle_study: no run finished; nothing to report", file=sys.stderr)
        return 1
    evals = [e for run in done for e in json.loads((run / "eval.json").read_text())]
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "eval.json").write_text(json.dumps(evals, indent=2) + "\n")
    for path in write_report(done, args.out, args.out / "eval.json"):
        print(f"wrote {path}")
    return 0 if all(r.status != "failed" for r in results.values()) else 1


if __name__ == "__main__":
    # python -m policy_node.obstacle.cli train|eval ...: how a sweep's task runs a step.
    sys.exit({"train": train_main, "eval": eval_main}[sys.argv[1]](sys.argv[2:]))
