"""Commands: ``policy_train`` (one run), ``policy_eval`` (figures, optional shipping), ``policy_study``.

All three are ROS-free; each accepts ``--help``. Runs go to
``runs/policy/<task>/<space>/seed<k>/`` (git-ignored) unless ``--out`` says otherwise.
"""
from __future__ import annotations

import argparse
import json
import shlex
import sys
from pathlib import Path

from controller_node.spaces import ACTION_SPACES
from policy_node.run_dirs import RESULTS, RUNS, run_dir
from policy_node.timing import DEFAULT_CONTROL_HZ



def _task_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument("--task", choices=("reach", "push"), default="reach")
    p.add_argument("--control-hz", type=int, default=DEFAULT_CONTROL_HZ,
                   help="controller rate in training (240; the thesis's 120 is unstable here, see policy_node.envs; "
                        "up to 1000)")
    p.add_argument("--profile", default="nominal", help="simulator profile (nominal, gap, gap_harsh)")


def train_main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="policy_train", description="Train one PPO policy (task, action space, seed).")
    _task_arg(p)
    p.add_argument("--space", choices=ACTION_SPACES, default="JV")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--steps", type=int, default=100_000, help="environment steps (policy steps at 60 Hz)")
    p.add_argument("--out", type=Path, default=None, help="run directory (default runs/policy/<task>/<space>/seed<k>)")
    p.add_argument("--threads", type=int, default=1, help="torch threads (1 on the shared machine)")
    p.add_argument("--box-orientation", action="store_true", help="push: observe the box yaw (ground truth only)")
    p.add_argument("--safety", action="store_true",
                   help="train through the deployment safety layer (rate limiter, 5 Hz low-pass, torque limits)")
    p.add_argument("--reward", nargs="+", default=[], metavar="NAME=VALUE",
                   help="override reward weights (panda_common.tasks.rewards.RewardWeights), e.g. smooth=1.0")
    p.add_argument("--resume", action="store_true", help="continue the run's model.zip for --steps more steps")
    p.add_argument("--init", type=Path, default=None,
                   help="start from this trained model (a run's model.zip or checkpoints/ppo_<N>_steps.zip)")
    p.add_argument("--ppo", nargs="+", default=[], metavar="NAME=VALUE",
                   help="override PPO hyperparameters (training.PPO_HYPERPARAMETERS), e.g. gamma=0.99")
    p.add_argument("--checkpoint-every", type=int, default=50_000, help="env steps between checkpoints")
    p.add_argument("--log-std-init", type=float, default=None,
                   help="initial log std of PPO's Gaussian policy (default: training.POLICY_KWARGS' -1.0)")
    p.add_argument("--robot-model", choices=("panda", "fr3"), default="panda",
                   help="the simulated arm (fr3: reach only; run dir runs/policy/fr3/<task>/<space>/seed<k>)")
    args = p.parse_args(argv)
    if args.robot_model == "fr3" and args.task != "reach":
        p.error("--robot-model fr3 trains the reach task only (the FR3 model has no collision geometry)")
    from policy_node.training import PPO_HYPERPARAMETERS, TrainConfig, train

    ppo = {}
    for item in args.ppo:
        name, _, value = item.partition("=")
        if name not in PPO_HYPERPARAMETERS or not value:
            p.error(f"--ppo {item!r}: expected NAME=VALUE with NAME one of {', '.join(PPO_HYPERPARAMETERS)}")
        default = PPO_HYPERPARAMETERS[name]
        ppo[name] = float(value) if default is None else type(default)(float(value))
    env_kwargs: dict = {"safety": True} if args.safety else {}
    if args.reward:
        import dataclasses

        from panda_common.tasks import rewards
        base = rewards.REACH_WEIGHTS if args.task == "reach" else rewards.PUSH_WEIGHTS
        names = {f.name for f in dataclasses.fields(base)}
        changes = {}
        for item in args.reward:
            name, _, value = item.partition("=")
            if name not in names or not value:
                p.error(f"--reward {item!r}: expected NAME=VALUE with NAME one of {', '.join(sorted(names))}")
            changes[name] = float(value)
        env_kwargs["reward_weights"] = dataclasses.replace(base, **changes)
    if args.init is not None and args.resume:
        p.error("--init starts a new run from another model; --resume continues this run: not both")

    config = TrainConfig(task=args.task, action_space=args.space, seed=args.seed, total_steps=args.steps,
                         control_hz=args.control_hz, profile=args.profile, threads=args.threads,
                         box_orientation=args.box_orientation, resume=args.resume, ppo=ppo,
                         init=str(args.init) if args.init else "", checkpoint_every=args.checkpoint_every,
                         env_kwargs=env_kwargs, robot_model=args.robot_model,
                         **({} if args.log_std_init is None else {"log_std_init": args.log_std_init}))
    out = args.out or (run_dir(args.task, args.space, args.seed) if args.robot_model == "panda" else
                       run_dir(args.task, args.space, args.seed, runs=RUNS / args.robot_model))
    command = "policy_train " + " ".join(shlex.quote(a) for a in (sys.argv[1:] if argv is None else argv))
    path = train(config, out, command=command)
    print(f"saved {path}")
    return 0


def eval_main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="policy_eval",
                                description="Evaluate a trained policy (SR, ACC, ECV, NTE); JSON + markdown.")
    p.add_argument("model", type=Path, help="model.zip of a run (its train.json next to it), one of its "
                   "checkpoints/ppo_<N>_steps.zip, or a shipped policy's model.zip")
    p.add_argument("--profile", default=None, help="simulator profile (default: the one it was trained in)")
    p.add_argument("--control-hz", type=int, default=None, help="controller rate (default: the training rate)")
    p.add_argument("--safety", action=argparse.BooleanOptionalAction, default=None,
                   help="with (or without) the deployment safety layer (default: as trained)")
    p.add_argument("--push-episodes", type=int, default=30)
    p.add_argument("--reach-episodes", type=int, default=0,
                   help="reach: episodes with sampled goals after the 27-goal grid")
    p.add_argument("--action-delay", type=int, default=0,
                   help="policy-level latency: each action is applied this many policy steps after its decision")
    p.add_argument("--out", type=Path, default=None, help="output prefix (default: <model dir>/eval)")
    p.add_argument("--ship", action="store_true", help="copy into policy_node/policies and update the manifest")
    args = p.parse_args(argv)
    from stable_baselines3 import PPO

    from policy_node.evaluation import evaluate, write_reports
    from policy_node.policy_store import ship, trained_settings, training_metadata

    shipped = args.model.with_name("policy.json")
    meta = json.loads(shipped.read_text()) if shipped.is_file() else training_metadata(args.model)
    if args.ship and args.action_delay:
        p.error("--ship records the policy's own evaluation, not one with --action-delay")
    model = PPO.load(args.model, device="cpu")
    settings = trained_settings(meta)
    if args.control_hz:
        settings["control_hz"] = args.control_hz
    if args.safety is not None:
        settings["safety"] = args.safety
    summary = evaluate(model, meta["task"], meta["action_space"], profile=args.profile or meta["profile"],
                       push_episodes=args.push_episodes, reach_episodes=args.reach_episodes,
                       action_delay=args.action_delay, **settings)
    out = args.out or args.model.with_name("eval")
    write_reports([summary], out, f"{meta['task']} {meta['action_space']}")
    print(json.dumps({k: v for k, v in summary.items() if k != "per_episode"}, indent=1))
    if args.ship:
        print(f"shipped {ship(args.model, summary)}")
    return 0


def study_main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="policy_study",
        description="The action-space study of one task: train and evaluate every (space, seed) run that is "
                    "missing on Ray (a killed run resumes from its last checkpoint), then write the Table 6.1-like "
                    "table (markdown + CSV) and learning curves (PNG) from the runs' records.")
    _task_arg(p)
    p.add_argument("--spaces", nargs="+", choices=ACTION_SPACES, default=list(ACTION_SPACES))
    p.add_argument("--seeds", nargs="+", type=int, default=[0, 1])
    p.add_argument("--steps", type=int, default=80_000, help="training steps of each run")
    p.add_argument("--stages", type=int, default=4, help="training stages reported in the table")
    p.add_argument("--checkpoint-every", type=int, default=None,
                   help="env steps between a run's checkpoints (default: policy_train's)")
    p.add_argument("--no-train", action="store_true", help="only aggregate the runs that exist")
    p.add_argument("--ship", action="store_true", help="ship the best-evaluated seed of every space")
    p.add_argument("--out", type=Path, default=RESULTS)
    p.add_argument("--runs", type=Path, default=RUNS, help="runs root: <runs>/<task>/<space>/seed<k>")
    from policy_node.sweep import add_arguments
    add_arguments(p)
    args = p.parse_args(argv)
    from policy_node.study import run_study

    try:
        result = run_study(task=args.task, spaces=args.spaces, seeds=args.seeds, steps=args.steps,
                           stages=args.stages, train_missing=not args.no_train, ship_best=args.ship, out=args.out,
                           control_hz=args.control_hz, profile=args.profile, runs=args.runs,
                           ray_address=args.ray_address, num_cpus=args.num_cpus, cpus_per_run=args.cpus_per_run,
                           gpus_per_run=args.gpus_per_run, checkpoint_every=args.checkpoint_every)
    except ValueError as e:
        p.error(str(e))
    return 0 if all(r.status != "failed" for r in result["runs"].values()) else 1


if __name__ == "__main__":
    sys.exit(train_main())
