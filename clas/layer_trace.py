"""``python -m clas.layer_trace --seed S --out F.json``: what the safety layer does to each joint of a lifting episode.

Runs one episode of the graph's ROS-free composition (:func:`clas.decentralised.run_graph_episode`, safety
layer on) and records, every ``--every`` policy steps and per arm, the pot height and per joint: the
measured position's distance to its limits, how far the layer's commanded position runs ahead of the
measured one (the rate limiter integrates the commanded velocity; under the pot's load the kv law lets it
run ahead), the commanded position's distance to the limit it moves towards, and the commanded and measured
velocities. docs/clas.md ("Braking on the measured joints") reads the layer's joint-limit braking off it.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from clas.agent import ClasAgent
from clas.decentralised import DEFAULT_POLICY_DIR, run_graph_episode
from clas.deployed_env import DeployedLift, loop_settings


def _rounded(x: np.ndarray) -> list[float]:
    return [round(float(v), 4) for v in x]


def trace(policy_dir: Path, seed: int, steps: int, every: int) -> list[dict[str, Any]]:
    """Per ``every``-th policy step and arm: the quantities of the module notes."""
    agents = [ClasAgent(policy_dir, i) for i in range(2)]
    rows: list[dict[str, Any]] = []

    def observe(k: int, lift: DeployedLift) -> None:
        if (k + 1) % every:
            return
        for arm, loop in enumerate(lift.loops):
            ctrl = loop.controller
            q, qd, _ = lift.core.joint_state(arm)
            q_cmd, qd_cmd = ctrl.targets
            lead = q_cmd - q
            towards = np.where(lead >= 0, ctrl.limits.q_max - q_cmd, q_cmd - ctrl.limits.q_min)
            rows.append({"step": k + 1, "arm": arm, "pot_height": lift.core.sim.pot_height(),
                         "q_to_lower_limit": _rounded(q - ctrl.limits.q_min),
                         "q_to_upper_limit": _rounded(ctrl.limits.q_max - q),
                         "command_lead": _rounded(lead), "command_to_limit": _rounded(towards),
                         "qd_commanded": _rounded(qd_cmd), "qd_measured": _rounded(qd)})

    run_graph_episode(agents, seed, loop_settings(), steps, observe=observe)
    return rows


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="clas.layer_trace", description=__doc__.splitlines()[0])
    p.add_argument("--policy-dir", type=Path, default=DEFAULT_POLICY_DIR)
    p.add_argument("--seed", type=int, default=20000)
    p.add_argument("--steps", type=int, default=200, help="policy steps (20 Hz)")
    p.add_argument("--every", type=int, default=25, help="record every N policy steps")
    p.add_argument("--out", type=Path, required=True)
    args = p.parse_args(sys.argv[1:] if argv is None else argv)
    import torch
    torch.set_num_threads(1)
    rows = trace(args.policy_dir, args.seed, args.steps, args.every)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({"command": "python -m clas.layer_trace " + " ".join(
        sys.argv[1:] if argv is None else argv), "policy_dir": str(args.policy_dir), "rows": rows}, indent=1) + "\n")
    for r in rows:
        print(f"step {r['step']:4d} arm {r['arm']} pot {r['pot_height']:.3f} m  max lead "
              f"{max(np.abs(r['command_lead'])):.2f} rad  joints with the command at a limit: "
              f"{[j for j, d in enumerate(r['command_to_limit']) if d < 1e-3]}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
