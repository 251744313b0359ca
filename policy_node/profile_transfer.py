"""``python -m policy_node.profile_transfer``: the shipped policies of a task, ROS-free, on each robot profile.

Does a harsher stand-in for the real robot make policies that succeed in simulation fail (the thesis's
chapter 6 finding our ``gap`` profile could not show, issue #26)? Each shipped policy of ``--task`` is
evaluated as trained (its control rate, its controller settings, the safety layer as trained) on the
conditions ``PROFILE[+dDELAY]``: a dynamics profile (sim_bridge.profiles) and a policy-level latency in
policy steps (policy_node.evaluation.DelayedPolicy). Reach: the 27-goal grid; push: ``--push-episodes``
seeded episodes. One shipped policy (one seed) per space: a space's drop is a measurement of that policy.

Each (space, condition) is written as ``OUT/<space>_<condition>.json`` and not recomputed when present,
so runs over different ``--spaces`` can share ``OUT``; ``OUT/table.md`` and ``OUT/table.json`` are made
from every file there.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from controller_node.spaces import ACTION_SPACES

DEFAULT_CONDITIONS = ("nominal", "gap", "gap_harsh", "gap_harsh+d1", "gap_harsh+d2")


def parse_condition(text: str) -> tuple[str, int]:
    """``"gap_harsh+d1"`` -> ("gap_harsh", 1); ``"gap"`` -> ("gap", 0)."""
    from sim_bridge.profiles import PROFILES

    profile, _, delay = text.partition("+d")
    if profile not in PROFILES:
        raise ValueError(f"condition {text!r}: unknown profile {profile!r}; one of {', '.join(PROFILES)}")
    try:
        steps = int(delay) if delay else 0
    except ValueError:
        raise ValueError(f"condition {text!r}: the delay after +d must be an integer of policy steps") from None
    if steps < 0:
        raise ValueError(f"condition {text!r}: the delay must be >= 0 policy steps")
    return profile, steps


def evaluate_condition(task: str, space: str, condition: str, push_episodes: int, progress: bool) -> dict:
    from stable_baselines3 import PPO

    from policy_node.evaluation import evaluate
    from policy_node.policy_store import POLICY_ROOT, read_policy_info, trained_settings

    model_path = POLICY_ROOT / task / space / "model.zip"
    info = read_policy_info(model_path)
    profile, delay = parse_condition(condition)
    model = PPO.load(model_path, device="cpu")
    summary = evaluate(model, task, space, profile=profile, push_episodes=push_episodes, progress=progress,
                       action_delay=delay, **trained_settings(info))
    summary["condition"] = condition
    summary["policy"] = str(model_path.relative_to(POLICY_ROOT))
    return summary


def success_interval(summary: dict) -> tuple[float, float]:
    """The 95 % Wilson score interval of a summary's success rate, in %."""
    from panda_common.statistics import wilson_interval

    n = int(summary["episodes"])
    return wilson_interval(round(summary["success_rate"] * n / 100.0), n)


def table(out: Path, task: str) -> tuple[str, list[dict]]:
    """The markdown table of every ``OUT/<space>_<condition>.json`` and its rows."""
    from policy_node.evaluation import json_safe

    found = [json.loads(p.read_text()) for p in sorted(out.glob("*.json")) if p.name != "table.json"]
    found = [s for s in found if s.get("task") == task]
    conditions = sorted({s["condition"] for s in found}, key=lambda c: (DEFAULT_CONDITIONS + (c,)).index(c))
    spaces = [s for s in ACTION_SPACES if any(r["action_space"] == s for r in found)]
    by = {(s["action_space"], s["condition"]): s for s in found}
    lines = [f"### {task}: shipped policies, ROS-free, per robot profile (SR [%] [95 % Wilson interval] / "
             "ACC mean [cm])", "",
             "| space | " + " | ".join(conditions) + " |", "|---|" + "---|" * len(conditions)]
    rows = []
    for space in spaces:
        cells = []
        for c in conditions:
            s = by.get((space, c))
            if s is None:
                cells.append("–")
                continue
            lo, hi = success_interval(s)
            cells.append(f"{s['success_rate']:.0f} [{lo:.0f}, {hi:.0f}] / {s['acc_cm_mean']:.1f}")
            lo, hi = success_interval(s)
            rows.append(json_safe({**{k: v for k, v in s.items() if k != "per_episode"},
                                   "success_ci95": [lo, hi]}))
        lines.append(f"| {space} | " + " | ".join(cells) + " |")
    episodes = sorted({s["episodes"] for s in found})
    lines += ["", f"Episodes per cell: {', '.join(map(str, episodes))}; one shipped policy (one seed) per space; "
              "`+dN`: each action applied N policy steps after its decision."]
    return "\n".join(lines) + "\n", rows


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m policy_node.profile_transfer", description=__doc__.split("\n\n")[1],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--task", choices=("reach", "push"), default="reach")
    p.add_argument("--spaces", nargs="+", default=None, help="action spaces (default: every shipped one)")
    p.add_argument("--conditions", nargs="+", default=list(DEFAULT_CONDITIONS),
                   help="PROFILE or PROFILE+dN (N policy steps of latency)")
    p.add_argument("--push-episodes", type=int, default=30)
    p.add_argument("--out", type=Path, required=True, help="output directory")
    p.add_argument("--no-progress", action="store_true")
    args = p.parse_args(argv)
    from policy_node.evaluation import json_safe
    from policy_node.policy_store import POLICY_ROOT

    try:
        for c in args.conditions:
            parse_condition(c)
    except ValueError as e:
        p.error(str(e))
    shipped = [s for s in ACTION_SPACES if (POLICY_ROOT / args.task / s / "model.zip").is_file()]
    spaces = args.spaces or shipped
    missing = [s for s in spaces if s not in shipped]
    if missing:
        p.error(f"no shipped {args.task} policy for {', '.join(missing)}; shipped: {', '.join(shipped)}")
    args.out.mkdir(parents=True, exist_ok=True)
    for space in spaces:
        for condition in args.conditions:
            path = args.out / f"{space}_{condition}.json"
            if path.is_file():
                continue
            summary = evaluate_condition(args.task, space, condition, args.push_episodes, not args.no_progress)
            path.write_text(json.dumps(json_safe(summary), indent=1) + "\n")
            print(f"{space} {condition}: SR {summary['success_rate']:.0f} %, ACC {summary['acc_cm_mean']:.1f} cm",
                  flush=True)
    text, rows = table(args.out, args.task)
    (args.out / "table.md").write_text(text)
    (args.out / "table.json").write_text(json.dumps(rows, indent=1) + "\n")
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
