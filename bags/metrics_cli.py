"""bag_metrics: OTE, ECV, NTE, ACC and success of recorded episodes, as JSON and markdown."""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from controller_node.config import ControllerConfig

USAGE = """usage: bag_metrics BAG [BAG ...] --action-space NAME [--replay-profile nominal]
                   [--policy-dt 0.016667] [--controller-params FILE] [--task reach|push]
                   [--seed N] [--success-distance M] [--json OUT.json] [--markdown OUT.md]

Replays the policy actions of every episode in the bags open-loop through the
controller library and the sim-bridge core on the replay profile (default
nominal) from the recorded initial state, and reports the offline trajectory
error (thesis Eq. 6.7) in configuration space (rad) and task space (cm), plus
ECV (Eq. 6.5) and NTE (Eq. 6.6) as the controller published them, ACC (final
distance to the goal, cm) and success. Prints markdown; --json/--markdown
also write files. Exit status 2 with the reason when a bag lacks what is needed.
"""


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="bag_metrics", usage=USAGE, add_help=False)
    p.add_argument("bags", nargs="*")
    p.add_argument("-h", "--help", action="store_true")
    p.add_argument("--action-space", required=False)
    p.add_argument("--replay-profile", default="nominal")
    p.add_argument("--policy-dt", type=float, default=None)
    p.add_argument("--controller-params", type=Path, default=None)
    p.add_argument("--task", default=None)
    p.add_argument("--seed", type=int, default=None)
    p.add_argument("--success-distance", type=float, default=None)
    p.add_argument("--json", type=Path, default=None)
    p.add_argument("--markdown", type=Path, default=None)
    return p


def controller_parameters(path: Path, node: str | None = None) -> tuple[dict, float | None]:
    """ControllerConfig fields (and policy_dt) from a ROS params YAML: the ``node`` section
    (a graph's merged params file: "controller"), or the first one."""
    from controller_node.config import CONFIG_FIELDS
    from panda_common.parameters import WILDCARD, node_section, read_params_file
    sections = read_params_file(path)
    if node is not None and node not in sections:
        raise ValueError(f"{path}: no {node}: ros__parameters: section")
    if node is None:  # a graph's merged params file: its controller section
        node = "controller" if "controller" in sections else next(n for n in sections if n != WILDCARD)
    params = node_section(sections, node)
    overrides = {k: (np.asarray(v, dtype=float) if isinstance(v, list) else v)
                 for k, v in params.items() if k in CONFIG_FIELDS and k != "safety"}
    dt = params.get("policy_dt")
    return overrides, (float(dt) if dt is not None else None)


def controller_config_of_run(log_dir: Path) -> ControllerConfig:
    """The controller settings a graph run used: its merged params file (the policy's, see graph_profiles)."""
    from controller_node.config import ControllerConfig

    return ControllerConfig(**controller_parameters(Path(log_dir) / "params.yaml", node="controller")[0])


def main(args: list[str] | None = None) -> int:
    argv = sys.argv[1:] if args is None else args
    opts, unknown = _parser().parse_known_args(argv)
    if opts.help:
        print(USAGE)
        return 0
    if unknown or not opts.bags or not opts.action_space:
        print(USAGE, file=sys.stderr)
        print(f"bag_metrics: {'unknown arguments ' + ' '.join(unknown) if unknown else 'give BAG(s) and --action-space'}",
              file=sys.stderr)
        return 2
    from bags.metrics import evaluate_bags
    from bags.reader import BagError
    from controller_node.spaces import ACTION_SPACES
    from controller_node.config import ControllerConfig
    from sim_bridge.profiles import PROFILES

    if opts.action_space not in ACTION_SPACES:
        print(f"bag_metrics: unknown action space {opts.action_space!r}; one of {', '.join(ACTION_SPACES)}",
              file=sys.stderr)
        return 2
    if opts.replay_profile not in PROFILES:
        print(f"bag_metrics: unknown profile {opts.replay_profile!r}; one of {', '.join(PROFILES)}",
              file=sys.stderr)
        return 2
    try:
        overrides, params_dt = (controller_parameters(opts.controller_params)
                                if opts.controller_params else ({}, None))
        config = ControllerConfig(**overrides)
        policy_dt = opts.policy_dt or params_dt or 1 / 60
        if not policy_dt > 0:
            raise ValueError(f"policy_dt must be > 0 s, got {policy_dt}")
        report = evaluate_bags(opts.bags, opts.action_space, opts.replay_profile, policy_dt, config,
                               opts.task, opts.seed, opts.success_distance)
    except (BagError, ValueError, OSError) as exc:
        print(f"bag_metrics: {exc}", file=sys.stderr)
        return 2
    text = report.markdown()
    print(text, end="")
    if opts.markdown:
        opts.markdown.parent.mkdir(parents=True, exist_ok=True)
        opts.markdown.write_text(text)
    if opts.json:
        opts.json.parent.mkdir(parents=True, exist_ok=True)
        opts.json.write_text(json.dumps(report.as_dict(), indent=2) + "\n")
    return 0
