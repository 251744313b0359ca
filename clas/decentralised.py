"""Decentralised CLAS execution without ROS: what the lifting graph computes, in one process, step by step.

The graph's parts, minus DDS: the sim bridge's core (:class:`sim_bridge.lift_sim.LiftBridgeCore`:
torque-driven arms at 1 kHz, a robot side per arm), one 1 kHz JV controller per arm
(:class:`controller_node.loop.ControlLoop`, the controller node's core, safety layer on) and one
:class:`clas.agent.ClasAgent` per arm acting at 20 Hz of sim time on its own arm's joint state and the
pot's pose. Lockstep order as in the graph: at a policy step's first physics step each agent decides on
the state stamped there, each controller takes the action, then ticks; the bridge steps once both
torques are in. Bridge core and controllers are :class:`clas.deployed_env.DeployedLift`, which also steps
the environment of ``clas_train --control controller``. The velocity-actuator training environment
(:class:`clas.envs.MultiPandaLiftEnv`) runs the same agents for comparison (:func:`run_env_episode`).

``python -m clas.decentralised --policy-dir D --seeds 0 1 2 [--controller key=value ...] --out F.json``
writes per seed the pot height at every policy step, the return (reward B.1, :func:`clas.envs.lift_reward`)
and success (the pot above 0.35 m and within 10° of level at the episode's end), for the graph's
composition and for the training environment.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from collections.abc import Callable
from typing import Any

import numpy as np

from clas.agent import ClasAgent
from clas.deployed_env import CONTROLLER_BASE, DeployedLift, loop_settings
from clas.envs import EPISODE_STEPS, MultiPandaLiftEnv, lift_reward
from controller_node.loop import LoopSettings
from sim_bridge.lift_sim import lifted

DEFAULT_POLICY_DIR = Path(__file__).resolve().parent / "policies" / "dual_lift" / "clas_fixed_layer_seed0"
__all__ = ["CONTROLLER_BASE", "DEFAULT_POLICY_DIR", "loop_settings", "run_env_episode", "run_graph_episode"]


def run_graph_episode(agents: list[ClasAgent], seed: int, settings: LoopSettings,
                      steps: int = EPISODE_STEPS, hold_steps: tuple[int, ...] = (),
                      observe: Callable[[int, DeployedLift], None] | None = None) -> dict[str, Any]:
    """One episode of the graph's composition (see the module notes).

    ``hold_steps[i]``: policy steps at the start without an action for arm i, its controller holding the
    measured position, as in a graph whose agent's first action came at that step (the controller's
    lockstep barrier lets sim time go on one policy step per timeout until an agent is up).
    ``observe(k, lift)``: called after policy step k (:mod:`clas.layer_trace` reads the controllers there)."""
    hold = tuple(hold_steps) + (0,) * (len(agents) - len(hold_steps))
    lift = DeployedLift(agents[0].scene, seed, settings)
    core = lift.core
    heights, tilts, rewards = [], [], []
    for k in range(steps):
        position, quat = core.sim.pot_pose()
        for i, agent in enumerate(agents):
            if k < hold[i]:
                continue
            q, qd, _ = core.joint_state(i)
            # An agent's first decision takes its state's own q for the TCP pose, as the agent node's does
            # (clas.agent_node: it has no state 1 ms before its first); at k = 0 the two are the same.
            q_pose = q if k == hold[i] else lift.q_before[i]
            lift.act(i, agent.act(agent.agent_observation(q, qd, q_pose), agent.central_observation(position, quat)))
        lift.advance()
        if observe is not None:
            observe(k, lift)
        height, cos_tilt = core.sim.pot_height(), core.sim.pot_cos_tilt()
        heights.append(height)
        tilts.append(cos_tilt)
        rewards.append(0.0 if lift.faulted else lift_reward(height, cos_tilt))
    return {"seed": seed, "pot_height": heights, "cos_tilt": tilts, "return": float(sum(rewards)),
            "final_height": heights[-1],
            "final_cos_tilt": cos_tilt, "success": bool(not lift.faulted and lifted(height, cos_tilt)),
            "unstable": lift.faulted, "watchdog_trips": [r.watchdog_trips for r in core.robots],
            "rejected_commands": [r.commands_rejected for r in core.robots]}


def run_env_episode(agents: list[ClasAgent], seed: int, steps: int = EPISODE_STEPS) -> dict[str, Any]:
    """The same agents in the training environment (velocity actuators, 1 ms physics)."""
    env = MultiPandaLiftEnv(agents[0].scene, max_episode_steps=steps, physics_dt=0.001)
    obs, _ = env.reset(seed=seed)
    heights, total, info = [], 0.0, {}
    for _ in range(steps):
        action = np.concatenate([a.act(obs[f"arm_{a.agent}"], obs["pot"]) for a in agents])
        obs, reward, terminated, truncated, info = env.step(action)
        heights.append(info["pot_height"])
        total += reward
        if terminated or truncated:
            break
    return {"seed": seed, "pot_height": heights, "return": float(total), "final_height": heights[-1],
            "final_cos_tilt": info["pot_cos_tilt"], "success": bool(info["is_success"]),
            "unstable": bool(info["unstable"])}


def _parse_overrides(items: list[str]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep:
            raise ValueError(f"--controller takes key=value, got {item!r}")
        out[key] = json.loads(value) if value[:1] in "[{" or value.replace(".", "", 1).replace("-", "", 1).isdigit() \
            else {"true": True, "false": False}.get(value, value)
    return out


def summary(episodes: list[dict[str, Any]]) -> dict[str, Any]:
    returns = [e["return"] for e in episodes]
    return {"mean_return": float(np.mean(returns)), "std_return": float(np.std(returns)),
            "success_rate": float(np.mean([e["success"] for e in episodes])),
            "mean_final_height": float(np.mean([e["final_height"] for e in episodes]))}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="clas.decentralised", description=__doc__.splitlines()[0])
    p.add_argument("--policy-dir", type=Path, default=DEFAULT_POLICY_DIR)
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    p.add_argument("--steps", type=int, default=EPISODE_STEPS, help="policy steps per episode (20 Hz)")
    p.add_argument("--controller", nargs="*", default=[], metavar="KEY=VALUE",
                   help="ControllerConfig overrides, e.g. lowpass_cutoff=20 stiffness=[600,600,600,600,250,150,50]")
    p.add_argument("--no-env", action="store_true", help="skip the training-environment reference")
    p.add_argument("--out", type=Path, default=None)
    args = p.parse_args(sys.argv[1:] if argv is None else argv)
    import torch
    torch.set_num_threads(1)
    try:
        overrides = _parse_overrides(args.controller)
        settings = loop_settings(**overrides)
        agents = [ClasAgent(args.policy_dir, i) for i in range(2)]
    except (ValueError, TypeError) as e:
        print(f"clas.decentralised: {e}", file=sys.stderr)
        return 2
    result: dict[str, Any] = {"policy_dir": str(args.policy_dir), "policy_steps": agents[0].steps,
                              "controller": {**CONTROLLER_BASE, **overrides}, "steps": args.steps,
                              "command": "python -m clas.decentralised " + " ".join(sys.argv[1:] if argv is None else argv)}
    start = time.monotonic()
    graph = [run_graph_episode(agents, s, settings, args.steps) for s in args.seeds]
    result["graph_ros_free"] = {"episodes": graph, **summary(graph)}
    if not args.no_env:
        env = [run_env_episode(agents, s, args.steps) for s in args.seeds]
        result["environment"] = {"episodes": env, **summary(env)}
    result["wall_s"] = time.monotonic() - start
    for name in ("graph_ros_free", "environment"):
        if name in result:
            r = result[name]
            per_seed = ", ".join(f"seed {e['seed']}: h {e['final_height']:.3f} m R {e['return']:.1f} "
                                 f"{'ok' if e['success'] else '--'}" for e in r["episodes"])
            print(f"{name}: return {r['mean_return']:.1f} ± {r['std_return']:.1f}, success {r['success_rate']:.0%} "
                  f"({per_seed})")
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(result, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
