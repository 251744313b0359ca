"""``graph``: start a profile's node graph (each node its own process) and watch it."""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path
from collections.abc import Callable

from panda_bringup.graph_launcher import ON_EXIT_POLICIES, GraphLauncher
from panda_bringup.graph_profiles import PROFILES, SIM_PROFILES
from panda_common.paths import executable, work_dir

ROOT = work_dir()


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="graph", description="Start a node graph: every node its own process, one params file, "
        "prefixed logs kept under log/graph/<run>/. Ctrl-C stops it cleanly.",
        epilog="profiles: " + "; ".join(f"{n}: {p.description}" for n, p in PROFILES.items()))
    p.add_argument("--profile", choices=sorted(PROFILES), default="reach")
    p.add_argument("--params", type=Path, default=None,
                   help="ROS 2 params file with a section per node (default panda_bringup/config/graph_<profile>.yaml)")
    p.add_argument("--on-exit", choices=ON_EXIT_POLICIES, default="stop",
                   help="when a node dies: stop the graph, or restart that node")
    p.add_argument("--max-restarts", type=int, default=3)
    p.add_argument("--duration", type=float, default=None, help="wall seconds to run (default: until Ctrl-C)")
    p.add_argument("--seed", type=int, default=None, help="first episode's seed (overrides the params file)")
    p.add_argument("--sim-profile", choices=SIM_PROFILES, default=None, help="robot: nominal, gap or gap_harsh")
    p.add_argument("--mode", choices=("lockstep", "realtime"), default=None,
                   help="sim bridge and controller mode (default: the params file's, lockstep)")
    p.add_argument("--record", type=Path, default=None, help="also run bag_recorder into this bag directory")
    p.add_argument("--without", nargs="*", default=[], metavar="NODE",
                   help="leave these nodes of the profile out (e.g. policy, to drive the graph yourself)")
    p.add_argument("--log-dir", type=Path, default=None, help="default log/graph/<profile>_<time>")
    p.add_argument("--quiet", action="store_true", help="keep node output in the logs only")
    return p


def build_launcher(args: argparse.Namespace, echo: Callable[[str], None] | None = print) -> GraphLauncher:
    """The launcher of a parsed command line (the merged params written into its log dir)."""
    from panda_bringup.graph_launcher import GraphLauncher, NodeSpec
    from panda_bringup.graph_profiles import (default_params_file, load_params, profile_by_name, run_params,
                                           write_params)
    profile = profile_by_name(args.profile)
    params_file = args.params or default_params_file(profile.name)
    log_dir = args.log_dir or ROOT / "log" / "graph" / f"{profile.name}_{time.strftime('%Y%m%d_%H%M%S')}"
    params = run_params(profile, load_params(params_file), seed=args.seed, sim_profile=args.sim_profile,
                        bag=args.record.resolve() if args.record else None,
                        without=tuple(getattr(args, "without", ()) or ()), mode=getattr(args, "mode", None))
    merged = write_params(params, Path(log_dir) / "params.yaml")
    specs = [NodeSpec(name, [str(executable(profile.executable_of(name)))]) for name in params]
    return GraphLauncher(specs, merged, log_dir, on_exit=args.on_exit, max_restarts=args.max_restarts,
                         echo=echo)


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(sys.argv[1:] if argv is None else argv)
    os.environ.setdefault("MUJOCO_GL", "egl")  # the sim renders headless; the nodes inherit this
    if args.max_restarts < 0:
        print("graph: --max-restarts must be >= 0", file=sys.stderr)
        return 2
    try:
        launcher = build_launcher(args, echo=None if args.quiet else print)
    except (ValueError, FileNotFoundError) as e:
        print(f"graph: {e}", file=sys.stderr)
        return 2
    print(f"[graph] {args.profile}: {', '.join(s.name for s in launcher.nodes)}; logs in {launcher.log_dir}")
    return launcher.run(duration=args.duration)


if __name__ == "__main__":
    sys.exit(main())
