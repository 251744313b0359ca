"""``clas_lift_graph``: CLAS lifting episodes through the ROS 2 graph (profile ``dual_lift_clas``), with their ROS-free twins.

Per seed: start the graph (lift_bridge, a controller and a CLAS agent per arm, every node its own
process, lockstep sim time), observe /sim/ground_truth/pot_pose and each arm's /arm_<i>/policy/action,
stop once ``steps`` policy steps have passed after the later agent's first action. Until an agent is up
its controller holds the arm and sim time goes on one policy step per barrier timeout; the policy step
of each agent's first action is recorded, and the ROS-free composition (:func:`clas.decentralised.run_graph_episode`)
runs the same seed with the same held steps, so the two are the same computation with and without DDS.

Per episode: the pot height at the end of every policy step from t = 0, the return (reward B.1,
:func:`clas.envs.lift_reward`, summed over the ``steps`` policy steps from the later first action),
success (the pot above 0.35 m and within 10° of level at the end). ``--out PREFIX`` writes
``PREFIX.json`` and ``PREFIX.md``.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import re
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

PROFILE = "dual_lift_clas"
STEP_S = 0.05  # one CLAS policy step (20 Hz)
# The barrier's timeout in these runs: longer than an agent's start on a loaded host, so that each agent is
# up and acting before the first wait for it ends. A wait that ends without the action lets the sim step on
# while the agent may still decide a step that is over, and the episode is no longer the ROS-free twin's
# (the profile's 5 s was too short once in three seeds at load 5-7).
PATIENT_BARRIER_S = 30.0
ATTEMPTS = 2  # a seed whose actions did not all land on time is run once more (reported)


def _tilt_cos(qw: float, qx: float, qy: float, qz: float) -> float:
    """cos of the angle between the pot's up axis and the world's: R[2, 2] of the quaternion."""
    return 1.0 - 2.0 * (qx * qx + qy * qy)


def run_graph(seed: int, steps: int, out: Path, timeout: float, policy_dir: Path | None = None,
              overrides: dict[str, dict[str, Any]] | None = None,
              inspect: Callable[[Any], Any] | None = None) -> dict[str, Any]:
    """One graph episode; returns first-action steps, per-step pot heights and tilts, every action's stamp
    per arm, and ``inspect(node)``'s result: called with the observer's rclpy node once every agent has
    acted (the whole graph is up), e.g. to look at the ROS graph. It is called every 0.1 s from then on
    and its last result other than None is returned; the episode does not end before there is one. Node
    names and endpoints reach this observer's graph by their own discovery, which on a loaded host can come
    after the agents' first actions, so ``inspect`` returns None while its view is not complete yet."""
    from geometry_msgs.msg import PoseStamped
    from msg_defs.msg import PolicyAction
    from rosgraph_msgs.msg import Clock

    from panda_bringup.graph_launcher import GraphLauncher, NodeSpec
    from panda_bringup.graph_observer import GraphObserver
    from panda_bringup.graph_profiles import default_params_file, load_params, profile_by_name, run_params, write_params
    from panda_common import topics
    from panda_common.messages import stamp_s
    from panda_common.paths import executable

    profile = profile_by_name(PROFILE)
    base = load_params(default_params_file(PROFILE))
    for node, values in (overrides or {}).items():
        base.setdefault(node, {}).update(values)
    if policy_dir is not None:
        for node in profile.nodes:
            if node.startswith("clas_agent"):
                base[node]["policy_dir"] = str(policy_dir)
    params = run_params(profile, base, seed=seed)
    params_file = write_params(params, out / "params.yaml")
    launcher = GraphLauncher([NodeSpec(n, [str(executable(profile.executable_of(n)))]) for n in params],
                             params_file, out / "log", on_exit="stop", max_restarts=0, echo=None)
    observer = GraphObserver("lift_episode_observer")
    node = observer.node
    poses: dict[int, tuple[float, float]] = {}  # sim ms -> (height, cos tilt)
    first: dict[int, float] = {}
    actions = [0, 0]
    stamps: list[list[int]] = [[], []]  # ms of sim time
    inspected: Any = None
    state = {"now": 0.0}

    def on_pose(msg: PoseStamped) -> None:
        ms = round(stamp_s(msg.header.stamp) * 1000)
        o = msg.pose.orientation
        poses[ms] = (msg.pose.position.z, _tilt_cos(o.w, o.x, o.y, o.z))

    seqs: list[set[int]] = [set(), set()]

    def on_action(arm: int):
        def take(msg: PolicyAction) -> None:
            if msg.seq in seqs[arm]:
                return  # a copy an agent resent while the sim waited at its step (clas.agent_node)
            seqs[arm].add(msg.seq)
            actions[arm] += 1
            stamps[arm].append(round(stamp_s(msg.header.stamp) * 1000))
            first.setdefault(arm, stamp_s(msg.header.stamp))
        return take

    node.create_subscription(PoseStamped, topics.GT_POT_POSE.name, on_pose, topics.qos_for(topics.GT_POT_POSE))
    node.create_subscription(Clock, topics.CLOCK_TOPIC.name, lambda m: state.update(now=stamp_s(m.clock)),
                             topics.qos_for(topics.CLOCK_TOPIC))
    for arm in range(2):
        name = topics.in_namespace(topics.POLICY_ACTION, topics.arm_namespace(arm)).name
        node.create_subscription(PolicyAction, name, on_action(arm), topics.qos_for(topics.POLICY_ACTION))

    last_inspection = [-1.0]  # wall s: the graph queries cost ~ms and done() runs after every message

    def done() -> bool:
        nonlocal inspected
        if len(first) == 2 and inspect is not None and time.monotonic() - last_inspection[0] >= 0.1:
            last_inspection[0] = time.monotonic()
            view = inspect(node)
            inspected = inspected if view is None else view
        return (len(first) == 2 and state["now"] >= max(first.values()) + steps * STEP_S + 0.02
                and (inspect is None or inspected is not None))

    try:
        wall = observer.run(launcher, done, timeout,
                            what=lambda: f"seed {seed}: the episode (sim time {state['now']:.2f} s)")
    finally:
        observer.close(launcher)
    hold = [first_action_step(launcher.log_dir / f"clas_agent_{a}.log") for a in range(2)]
    barrier = [barrier_counts(launcher.log_dir / f"controller_{a}.log") for a in range(2)]
    for a in range(2):
        barrier[a]["pose_lag_misses"] = pose_lag_misses(launcher.log_dir / f"clas_agent_{a}.log")
    total = max(hold) + steps
    heights, tilts, sampled, missing = [], [], [], 0
    for k in range(total):
        end = round((k + 1) * STEP_S * 1000)
        sample = poses.get(end)
        sampled.append(math.nan if sample is None else sample[0])
        if sample is None:  # best effort: the nearest earlier sample (10 ms apart when none was lost before it)
            missing += 1
            earlier = [t for t in poses if t <= end]
            sample = poses[max(earlier)] if earlier else (math.nan, math.nan)
        heights.append(sample[0])
        tilts.append(sample[1])
    # pot_height fills a lost sample with an earlier one, for the episode's outcome; a comparison with the
    # ROS-free twin step by step takes pot_height_sampled, NaN there: an earlier stand-in is another moment
    # of a moving pot (in a CI run a burst of lost samples put two steps' stand-ins 4 and 24 mm off).
    return {"hold_steps": hold, "pot_height": heights, "pot_height_sampled": sampled, "cos_tilt": tilts,
            "missing_samples": missing,
            "actions": actions, "barrier": barrier,
            # Every action applied at the step it was decided for: no barrier timeout, and before the first
            # action exactly the steps before it went on without one (else the ROS-free twin is another episode).
            # And every o_i from the state 1 ms before (after the first decision, clas.agent_node).
            "on_time": all(b["timeouts"] == 0 and b["startup_steps"] == h - 1 and b["pose_lag_misses"] == 0
                           for b, h in zip(barrier, hold)),
            "action_stamps_ms": stamps, "inspected": inspected, "wall_s": wall,
            "log_dir": str(launcher.log_dir)}


def first_action_step(log: Path) -> int:
    """The policy step of an agent's first action, from its log: the observer may have missed the message
    (a reliable subscription still being discovered loses what was sent before it matched)."""
    from clas.agent_node import FIRST_ACTION

    found = re.search(re.escape(FIRST_ACTION) + r" ([0-9.]+) s", log.read_text() if log.is_file() else "")
    if found is None:
        raise RuntimeError(f"{log} does not say when the agent's first action was")
    return round(float(found.group(1)) / STEP_S)


def barrier_counts(log: Path) -> dict[str, int]:
    """A controller's policy-barrier counters, from the line it prints at exit (controller_node.node)."""
    found = re.search(r"policy barrier: (\d+) waits, (\d+) timeouts, (\d+) steps before the first action",
                      log.read_text() if log.is_file() else "")
    if found is None:
        raise RuntimeError(f"{log} has no policy-barrier counters")
    return dict(zip(("waits", "timeouts", "startup_steps"), (int(g) for g in found.groups())))


def pose_lag_misses(log: Path) -> int:
    """An agent's decisions after its first without the joint state 1 ms before (its exit line)."""
    found = re.search(r"(\d+) steps after the first without the state 1 ms before",
                      log.read_text() if log.is_file() else "")
    if found is None:
        raise RuntimeError(f"{log} has no exit line")
    return int(found.group(1))


def height_difference(graph: list[float], free: list[float]) -> float:
    """Largest |graph - ROS-free| pot height over the policy steps the observer has a sample of (NaN where
    it has none: the first ones may precede its discovery of the bridge, and best-effort samples get lost)."""
    pairs = [(a, b) for a, b in zip(graph, free, strict=True) if math.isfinite(a)]
    if len(pairs) < len(graph) // 2:
        raise RuntimeError(f"only {len(pairs)} of {len(graph)} pot heights observed")
    return max(abs(a - b) for a, b in pairs)


def episode_outcome(heights: list[float], tilts: list[float], window: tuple[int, int]) -> dict[str, Any]:
    from clas.envs import lift_reward
    from sim_bridge.lift_sim import lifted

    lo, hi = window
    ret = float(sum(lift_reward(heights[k], tilts[k]) for k in range(lo, hi)))
    h, c = heights[hi - 1], tilts[hi - 1]
    return {"return": ret, "final_height": h, "final_cos_tilt": c,
            "success": lifted(h, c)}


def ros_free(seed: int, steps: int, hold: list[int], policy_dir: Path | None, safety: bool = True) -> dict[str, Any]:
    import torch

    from clas.agent import ClasAgent
    from clas.decentralised import DEFAULT_POLICY_DIR, loop_settings, run_env_episode, run_graph_episode

    torch.set_num_threads(1)
    agents = [ClasAgent(policy_dir or DEFAULT_POLICY_DIR, i) for i in range(2)]
    start = time.monotonic()
    result = run_graph_episode(agents, seed, loop_settings(safety=safety), max(hold) + steps, tuple(hold))
    result["wall_s"] = time.monotonic() - start
    result["policy_steps"] = agents[0].steps
    # The same agents in the training environment (velocity actuators, no safety layer, no held steps).
    result["environment"] = {k: v for k, v in run_env_episode(agents, seed, steps).items() if k != "pot_height"}
    return result


def on_time(episode: dict[str, Any]) -> str:
    text = "yes" if episode["on_time"] else "no"
    return text + (f" (run {episode['attempts']})" if episode["attempts"] > 1 else "")


def markdown(result: dict[str, Any]) -> str:
    lines = [f"# CLAS dual-arm lift through the ROS 2 graph ({PROFILE})", "",
             f"Policy: `{result['policy_dir']}` ({result['policy_steps']} training steps). Command: "
             f"`{result['command']}`. Load (1-min average) before / after: {result['load_before']:.1f} / "
             f"{result['load_after']:.1f}. Controllers' safety layer "
             f"{'on' if result.get('safety_layer', True) else 'OFF (clas_lift_graph --no-safety-layer)'}. "
             f"Policy barrier timeout {PATIENT_BARRIER_S:g} s; a seed whose actions did not "
             f"all land on their steps is run again (at most {ATTEMPTS} runs).",
             "", "Return: reward B.1 summed over the episode's policy steps from the later agent's first action; "
             "success: pot above 0.35 m and within 10° of level at the end. ROS-free: the same composition "
             "(bridge core, controller cores, agent cores) in one process with the same held steps. Training env: "
             "the same agents in clas.envs.MultiPandaLiftEnv (velocity actuators, no safety layer), 1 ms physics.", "",
             "| seed | held steps (arm 0, 1) | every action on time, full o_i | graph: final height (m) | graph: return | graph: success | "
             "ROS-free: final height (m) | ROS-free: return | ROS-free: success | max abs height diff (m) | "
             "training env: return | training env: success | graph wall (s) |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for e in result["episodes"]:
        g, f = e["graph"], e["ros_free"]
        lines.append(f"| {e['seed']} | {e['hold_steps'][0]}, {e['hold_steps'][1]} | {on_time(e)} | "
                     f"{g['final_height']:.3f} | "
                     f"{g['return']:.1f} | {'yes' if g['success'] else 'no'} | {f['final_height']:.3f} | "
                     f"{f['return']:.1f} | {'yes' if f['success'] else 'no'} | {e['max_height_diff']:.2e} | "
                     f"{e['environment']['return']:.1f} | {'yes' if e['environment']['success'] else 'no'} | "
                     f"{e['graph_wall_s']:.0f} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="clas_lift_graph", description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    p.add_argument("--steps", type=int, default=500, help="policy steps (20 Hz) after the later first action")
    p.add_argument("--policy-dir", type=Path, default=None, help="a clas.export directory (default: the shipped one)")
    p.add_argument("--timeout", type=float, default=1800.0, help="wall seconds per episode")
    p.add_argument("--out", type=Path, default=None, help="PREFIX: writes PREFIX.json and PREFIX.md")
    p.add_argument("--log-dir", type=Path, default=None, help="default log/graph/dual_lift_clas_<time>")
    p.add_argument("--no-safety-layer", action="store_true",
                   help="both controllers (and the ROS-free twin's) without the deployment safety layer: what the "
                        "policy meets in training, for comparison; the profile's default is the layer on")
    args = p.parse_args(sys.argv[1:] if argv is None else argv)
    os.environ.setdefault("MUJOCO_GL", "egl")
    from clas.decentralised import DEFAULT_POLICY_DIR
    from panda_common.paths import work_dir

    log_root = args.log_dir or work_dir() / "log" / "graph" / f"{PROFILE}_{time.strftime('%Y%m%d_%H%M%S')}"
    result: dict[str, Any] = {"profile": PROFILE, "policy_dir": str(args.policy_dir or DEFAULT_POLICY_DIR),
                              "command": "clas_lift_graph " + " ".join(sys.argv[1:] if argv is None else argv),
                              "steps": args.steps, "load_before": os.getloadavg()[0], "episodes": []}
    patient = {f"controller_{i}": {"policy_barrier_timeout": PATIENT_BARRIER_S,
                                   **({"safety_layer": False} if args.no_safety_layer else {})} for i in range(2)}
    result["safety_layer"] = not args.no_safety_layer
    for seed in args.seeds:
        for attempt in range(1, ATTEMPTS + 1):
            graph = run_graph(seed, args.steps, log_root / f"seed{seed}_{attempt}", args.timeout, args.policy_dir,
                              overrides=patient)
            if graph["on_time"]:
                break
            print(f"seed {seed}: not every action landed on time (policy barrier {graph['barrier']}, held steps "
                  f"{graph['hold_steps']})" + ("; running it again" if attempt < ATTEMPTS else ""), flush=True)
        free = ros_free(seed, args.steps, graph["hold_steps"], args.policy_dir, safety=not args.no_safety_layer)
        result["policy_steps"] = free["policy_steps"]
        window = (max(graph["hold_steps"]), max(graph["hold_steps"]) + args.steps)
        diff = height_difference(graph["pot_height_sampled"], free["pot_height"])
        episode = {"seed": seed, "hold_steps": graph["hold_steps"], "graph_wall_s": graph["wall_s"],
                   "on_time": graph["on_time"], "barrier": graph["barrier"], "attempts": attempt,
                   "max_height_diff": diff, "missing_samples": graph["missing_samples"], "actions": graph["actions"],
                   "graph": {**episode_outcome(graph["pot_height"], graph["cos_tilt"], window),
                             "pot_height": graph["pot_height"]},
                   "ros_free": {**episode_outcome(free["pot_height"], free["cos_tilt"], window),
                                "pot_height": free["pot_height"]},
                   "environment": free["environment"]}
        result["episodes"].append(episode)
        g, f = episode["graph"], episode["ros_free"]
        print(f"seed {seed}: held {graph['hold_steps']}; graph h {g['final_height']:.3f} m R {g['return']:.1f} "
              f"{'ok' if g['success'] else '--'}; ROS-free h {f['final_height']:.3f} m R {f['return']:.1f} "
              f"{'ok' if f['success'] else '--'}; max |dh| {diff:.2e} m; "
              f"{'' if graph['on_time'] else 'NOT every action on time (barrier '}"
              f"{'' if graph['on_time'] else str(graph['barrier']) + '); '}{graph['wall_s']:.0f} s wall", flush=True)
    result["load_after"] = os.getloadavg()[0]
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.with_suffix(".json").write_text(json.dumps(result, indent=1) + "\n")
        args.out.with_suffix(".md").write_text(markdown(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
