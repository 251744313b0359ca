"""The reach graph on an FR3 through libfranka (profile ``reach_franky``), measured against franky-sim.

:func:`run_franka_episode` runs one recorded episode of the graph: ``franka_bridge`` (the robot),
the controller (JV, safety layer on, ``robot_model: fr3``), the policy (the shipped FR3 reach policy,
drawing the goal of episode ``seed`` itself: a robot has no scene) and the recorder. Everything runs
on wall time (libfranka's clock paces the loop; there is no /clock), so the episode lasts
``episode_s`` wall seconds from the policy's first action; the metrics put the bag on the robot's
own clock (:func:`on_robot_time`).

``python -m panda_bringup.franka_episode --episodes N`` (the study) starts the protocol simulator
(franky-sim's MuJoCo server, a separate MuJoCo FR3 that speaks libfranka's network protocol, at
half speed on this machine: :data:`SIMULATOR_SPEED`) on a loopback address of its own, runs N episodes through the graph
(the bridge moves the arm to the start posture before each: ``reset_on_start``), computes SR, ACC,
ECV and OTE from the bags (:mod:`bags.metrics`, the replay in our ``nominal`` simulated FR3) and the
same policy's figures in our simulator on the same goals (:func:`policy_node.evaluation.evaluate`
at the graph's settings: controller at 1 kHz, safety layer on), and writes both to
``franka_bridge/results/reach_franky_speed<speed>.{json,md}``: a sim-to-sim gap measured as the thesis measures
its sim-to-real gap.
"""
from __future__ import annotations

import argparse
import json
import os
import random
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from panda_common.paths import data_path, work_dir

if TYPE_CHECKING:
    from bags.reader import Episode

PROFILE = "reach_franky"
RESULTS = data_path("franka_bridge", "results")
EPISODE_S = 200 / 60  # s: the 200 policy steps of a training episode (policy_node.envs)
FRANKY_SIM_START_TIMEOUT = 60.0  # s
READY_LINE = "Connect to the server using"


def loopback_address() -> str:
    """A loopback address of its own: libfranka's ports are fixed, so two servers need two addresses."""
    r = random.SystemRandom()
    return f"127.{r.randint(100, 250)}.{r.randint(1, 250)}.{r.randint(1, 250)}"


@contextmanager
def franky_sim_server(address: str, log_path: Path, speed: float = 1.0, timeout: float = FRANKY_SIM_START_TIMEOUT
                      ) -> Iterator[subprocess.Popen]:
    """franky-sim's MuJoCo server on ``address``, ready to accept libfranka; terminated on exit.
    ``speed`` < 1: robot time runs slower than wall time (:mod:`panda_bringup.franky_sim_server`)."""
    log_path.parent.mkdir(parents=True, exist_ok=True)
    command = ([sys.executable, "-u", "-m", "franky_sim.run_server", "--simulator", "mujoco", "--hostname", address]
               if speed == 1.0 else
               [sys.executable, "-u", "-m", "panda_bringup.franky_sim_server", "--hostname", address,
                "--speed", str(speed)])
    with open(log_path, "w") as log:
        proc = subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT)
        try:
            deadline = time.monotonic() + timeout
            while READY_LINE not in log_path.read_text():
                if proc.poll() is not None or time.monotonic() > deadline:
                    raise RuntimeError(f"franky-sim did not start on {address}: {log_path.read_text()[-2000:]}")
                time.sleep(0.2)
            yield proc
        finally:
            if proc.poll() is None:
                proc.terminate()  # its loop ignores SIGINT
                try:
                    proc.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    proc.kill()
                    proc.wait()


# The protocol simulator on this shared 2-core machine: franky-sim's Python loop, the bridge, the
# controller, the policy and the recorder share two cores with other jobs, and a process that loses
# the CPU for 20 ms tripped the robot's 20 ms watchdog within 2 s of an episode (measured). The
# study therefore runs both watchdogs at 100 ms, as bench_franka_bridge does; a real arm keeps the
# profile's 20 ms (libfranka itself stops a robot whose commands miss its 1 ms cycle).
SIMULATOR_WATCHDOG = 0.1  # s
# The study's robot speed (robot time per wall time). At 1 the simulator, bridge, controller, policy and
# recorder need more than this machine's two cores: the controller took 2272 of 3436 robot states, its
# torques lagged the robot by up to 140 ms and joint 3 oscillated into its limits (measured, load 3.8);
# at 0.5 every robot cycle has 2 ms of wall time. The policy runs at 60 Hz of robot time (30 Hz wall).
SIMULATOR_SPEED = 0.5
POLICY_HZ = 60.0  # of robot time, as trained


def result_name(speed: float, torque_ramp: float | None = None) -> str:
    """``reach_franky_speed<speed>[_torque_ramp<r>]``: the study's result files under franka_bridge/results/
    (no ramp in the name: the profile's ``torque_ramp``)."""
    return f"reach_franky_speed{speed:g}" + ("" if torque_ramp is None else f"_torque_ramp{torque_ramp:g}")


def wall_seconds(speed: float) -> float:
    """Wall seconds an episode runs from its first action: the training episode's 200 steps of robot
    time at ``speed``, and a tenth more so that the cut at 200 steps (in robot time) finds them all."""
    return 1.1 * EPISODE_S / speed


def episode_params(robot_ip: str, seed: int, realtime_config: str = "ignore",
                   params_file: Path | None = None, watchdog: float = SIMULATOR_WATCHDOG,
                   speed: float = SIMULATOR_SPEED, torque_ramp: float | None = None) -> dict[str, Any]:
    """The profile's params file with the run's robot address, the protocol simulator's realtime setting,
    the reset before the first joint state, the goal of episode ``seed``, ``watchdog`` as the bridge's
    watchdog period and the controller's joint-state timeout, and the policy at 60 Hz of robot time for a
    robot running at ``speed``."""
    from panda_bringup.graph_profiles import default_params_file, load_params
    base = load_params(params_file or default_params_file(PROFILE))
    bridge = base.setdefault("franka_bridge", {})
    bridge.update(robot_ip=robot_ip, realtime_config=realtime_config, reset_on_start=True,
                  watchdog_period=float(watchdog))
    if torque_ramp is not None:
        bridge["torque_ramp"] = float(torque_ramp)
    base.setdefault("controller", {})["joint_state_timeout"] = float(watchdog)
    base.setdefault("policy", {}).update(goal_seed=int(seed), rate_hz=POLICY_HZ * speed)
    return base


def run_franka_episode(params: dict[str, Any], out: Path, bag: Path, seed: int, episode_s: float = EPISODE_S,
                       timeout: float = 180.0) -> dict[str, Any]:
    """One recorded episode of ``reach_franky`` with ``params`` ({node: {param: value}}); returns what the
    bridge reported (/sim/status at the end: commands applied and rejected, watchdog trips, and the
    /sim/events seen). RuntimeError when a node dies or the episode does not finish within ``timeout``."""
    from msg_defs.msg import BridgeStatus, EpisodeEvent, PolicyAction
    from panda_bringup.graph_cli import build_launcher
    from panda_bringup.graph_observer import GraphObserver
    from panda_bringup.graph_profiles import write_params
    from panda_common import topics

    params_file = write_params(params, out / f"graph_{PROFILE}.yaml")
    launcher = build_launcher(argparse.Namespace(
        profile=PROFILE, params=params_file, on_exit="stop", max_restarts=0, seed=seed, sim_profile=None,
        record=bag, log_dir=out / "log", without=(), mode=None), echo=None)
    observer = GraphObserver("franka_episode_observer")
    node = observer.node
    seen: dict[str, Any] = {"first_action": None, "actions": 0, "status": None, "events": []}

    def on_action(msg: PolicyAction) -> None:
        seen["actions"] += 1
        if seen["first_action"] is None:
            seen["first_action"] = time.monotonic()

    node.create_subscription(PolicyAction, topics.POLICY_ACTION.name, on_action, topics.qos_for(topics.POLICY_ACTION))
    node.create_subscription(BridgeStatus, topics.BRIDGE_STATUS.name, lambda m: seen.update(status=m),
                             topics.qos_for(topics.BRIDGE_STATUS))
    node.create_subscription(EpisodeEvent, topics.EPISODE_EVENTS.name,
                             lambda m: seen["events"].append((m.event, m.detail)),
                             topics.qos_for(topics.EPISODE_EVENTS))
    try:
        observer.run(launcher, lambda: seen["first_action"] is not None
                     and time.monotonic() - seen["first_action"] >= episode_s, timeout)
        observer.spin_for(1.5)  # the recorder takes in the last messages; the last status arrives
    finally:
        observer.close(launcher)
    status = seen["status"]
    return {
        "seed": int(seed), "actions_seen": seen["actions"],
        "events": [e for e, _ in seen["events"]],
        "event_details": [f"{e}: {d}" for e, d in seen["events"] if e != "rejected_command"][:20],
        **({} if status is None else {
            "robot_states": int(status.steps), "commands_applied": int(status.commands_applied),
            "commands_rejected": int(status.commands_rejected), "watchdog_trips": int(status.watchdog_trips),
            "joint_limit_hits": int(status.joint_limit_hits)}),
    }


def bag_figures(bag: Path, params_file: Path, seed: int, steps: int = 200, policy_hz: int = 60) -> dict[str, Any]:
    """SR, ACC, ECV, OTE of one episode's bag (its first ``steps`` policy steps, as a training episode).

    The metrics of :mod:`bags.metrics`, composed here with two allowances for a robot on wall time: the
    protocol simulator's Python loop stops when it loses the CPU (no state, no command, no robot time
    for tens of ms: the bridge published no state there, it is no message the recorder lost), so state
    gaps are reported (``max_state_gap_ms``) instead of refusing the bag; and a policy step that fell into
    such a stop has no controller state (the controller ticks on states) and is left out of ECV
    (``steps_without_state``). A bag that lacks anything else is refused (BagError)."""
    import numpy as np

    from bags.metrics import SUCCESS_DISTANCE, final_distance, offline_trajectory_error, replay_open_loop
    from bags.metrics_cli import controller_config_of_run
    from bags.reader import BagReader, MissingTopicError
    from panda_common.panda_model import PandaKinematics

    config = controller_config_of_run(params_file.parent)
    with BagReader(bag) as reader:
        episodes = [ep for ep in reader.episodes() if len(ep.actions)]
        reader_status = [(m.header.stamp.sec + m.header.stamp.nanosec * 1e-9, float(m.sim_time))
                         for _, m in reader.messages("/sim/status") if m.sim_time > 0.0]
    if len(episodes) != 1:
        raise MissingTopicError(f"bag {bag}: {len(episodes)} episodes with actions, expected 1")
    ep = on_robot_time(episodes[0], reader_status)
    ep = ep.first_steps(steps, policy_hz)
    # Wall time: the robot's states are no 1 ms grid (franky-sim's rate follows its CPU), so an action
    # can fall between the cut's last state and the cut itself; it acted on nothing the bag holds.
    ep = replace(ep, actions=ep.actions.select(ep.actions.t <= ep.joint_states.t[-1]))
    if ep.controller is None or not len(ep.controller) or set(ep.actions.action_space) != {"JV"}:
        raise MissingTopicError(f"bag {bag}: no controller states, or actions not all JV")
    kinematics = PandaKinematics(robot_model=config.robot_model)
    a_t, c = ep.actions.t, ep.controller
    last = []
    for i in range(len(a_t)):
        hi = a_t[i + 1] if i + 1 < len(a_t) else np.inf
        idx = np.flatnonzero((c.t >= a_t[i] - 1e-9) & (c.t < hi - 1e-9))
        if idx.size:
            last.append(int(idx[-1]))
    ecv = float(np.mean(c.ecv[last]))
    acc = final_distance(ep, "reach", kinematics)
    safety = bool(c.safety_layer_enabled[0])
    q_sim = replay_open_loop(ep, "JV", "reach", seed, "nominal", 1.0 / policy_hz, safety, config)
    ote, _, ote_cm, _ = offline_trajectory_error(ep, q_sim, kinematics)
    gaps = np.diff(ep.joint_states.t)
    duration = float(ep.joint_states.t[-1] - ep.joint_states.t[0])
    return {"success": bool(acc < SUCCESS_DISTANCE["reach"]), "acc_cm": 100.0 * acc, "ecv_pct": 100.0 * ecv,
            "ote_rad": float(ote), "ote_cm": float(ote_cm), "policy_steps": int(len(a_t)),
            "steps_without_state": int(len(a_t) - len(last)), "duration_s": duration,
            "states_per_s": float(len(ep.joint_states.t) / duration) if duration > 0 else 0.0,
            "max_state_gap_ms": float(gaps.max() * 1e3) if gaps.size else 0.0, "safety_layer": safety}


def on_robot_time(ep: Episode, status: list[tuple[float, float]]) -> Episode:
    """The episode with every stamp (wall time) mapped to the robot's clock, libfranka's
    ``RobotState.time`` that franka_bridge reports in /sim/status (10 Hz; linear in between): the policy
    steps, the replay and the gaps are then measured in the time the robot itself ran."""
    import numpy as np

    from bags.reader import MissingTopicError
    if len(status) < 2:
        raise MissingTopicError("no /sim/status with the robot's time: cannot put the episode on robot time")
    wall, robot = (np.array(v) for v in zip(*status))
    order = np.argsort(wall)
    wall, robot = wall[order], robot[order]
    slope = (robot[-1] - robot[0]) / (wall[-1] - wall[0])

    def f(t: np.ndarray) -> np.ndarray:  # beyond the first and last status: the mean rate
        out = np.interp(t, wall, robot)
        out = np.where(t < wall[0], robot[0] + slope * (t - wall[0]), out)
        return np.where(t > wall[-1], robot[-1] + slope * (t - wall[-1]), out)
    return replace(ep, joint_states=replace(ep.joint_states, t=f(ep.joint_states.t)),
                   actions=replace(ep.actions, t=f(ep.actions.t)),
                   controller=replace(ep.controller, t=f(ep.controller.t)) if ep.controller is not None else None)


def simulator_figures(seeds: list[int]) -> dict[str, Any]:
    """The same policy in our simulated FR3 on the same goals, at the graph's settings (1 kHz, safety layer)."""
    from stable_baselines3 import PPO

    from policy_node.envs import PandaEnv
    from policy_node.evaluation import run_episode
    from policy_node.policy_store import controller_config, policy_dir, read_policy_info

    path = policy_dir("reach", "JV", robot_model="fr3") / "model.zip"
    info = read_policy_info(path)
    model = PPO.load(path, device="cpu")
    env = PandaEnv("reach", "JV", control_hz=1000, profile="nominal", seed=0, safety=True,
                   controller_config=controller_config(info), robot_model="fr3")
    per = []
    for seed in seeds:
        r = run_episode(env, lambda obs: model.predict(obs, deterministic=True)[0], {"episode_seed": seed})
        per.append({"seed": seed, "success": bool(r.success), "acc_cm": 100.0 * r.final_distance,
                    "ecv_pct": 100.0 * r.ecv, "nte": r.nte})
    env.close()
    return {"policy": str(path.relative_to(work_dir())), "per_episode": per, **summary(per)}


def summary(per: list[dict[str, Any]]) -> dict[str, Any]:
    import numpy as np

    def stat(key: str) -> dict[str, float]:
        values = np.array([p[key] for p in per if p.get(key) is not None], dtype=float)
        return {"mean": float(values.mean()), "std": float(values.std()), "max": float(values.max())}
    out = {"episodes": len(per), "success_rate_pct": 100.0 * float(np.mean([p["success"] for p in per])),
           "acc_cm": stat("acc_cm"), "ecv_pct": stat("ecv_pct")}
    if all("ote_rad" in p for p in per):
        out.update(ote_rad=stat("ote_rad"), ote_cm=stat("ote_cm"))
    return out


def markdown(record: dict[str, Any]) -> str:
    f, s = record["franky_sim"], record["simulator"]

    def row(name: str, x: dict[str, Any]) -> str:
        ote = (f"{x['ote_rad']['mean']:.3f} rad / {x['ote_cm']['mean']:.2f} cm" if "ote_rad" in x else "—")
        return (f"| {name} | {x['episodes']} | {x['success_rate_pct']:.0f} | {x['acc_cm']['mean']:.2f} ± "
                f"{x['acc_cm']['std']:.2f} (max {x['acc_cm']['max']:.2f}) | {x['ecv_pct']['mean']:.1f} | {ote} |")
    lines = ["# FR3 reach JV: our simulator → franky-sim through the graph", "",
             f"Command: `{record['command']}`; {record['date']}; load average {record['load_average']}.", "",
             "| where | episodes | SR [%] | ACC [cm] | ECV [%] | OTE (replay in our nominal FR3) |",
             "|---|---|---|---|---|---|",
             row("our simulator (ROS-free, 1 kHz, safety layer)", s),
             row("franky-sim via franka_bridge (graph, wall time)", f), "",
             f"Recordings the metrics refused and ran again: {len(f.get('refused_recordings', []))} "
             "(see the JSON for why).", "",
             "Per episode (franky-sim): seed, ACC cm, ECV %, OTE rad, robot states/s in the bag, the longest "
             "stop of the robot's loop (ms), policy steps without a controller state, commands applied / "
             "rejected, watchdog trips:", ""]
    for p in f["per_episode"]:
        lines.append(f"- {p['seed']}: {p['acc_cm']:.2f}, {p['ecv_pct']:.1f}, {p['ote_rad']:.3f}, "
                     f"{p['states_per_s']:.0f}, {p['max_state_gap_ms']:.0f}, {p['steps_without_state']}, "
                     f"{p.get('commands_applied')} / {p.get('commands_rejected')}, {p.get('watchdog_trips')}")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m panda_bringup.franka_episode", description=__doc__.split("\n\n")[0])
    p.add_argument("--episodes", type=int, default=5)
    p.add_argument("--seed0", type=int, default=None, help="first episode's goal seed (default: the policy "
                   "evaluation's sampled-goal seeds, policy_node.evaluation.REACH_EVAL_SEED0)")
    p.add_argument("--runs", type=Path, default=work_dir() / "runs" / "franka", help="bags and logs")
    p.add_argument("--out", type=Path, default=RESULTS, help="where reach_franky_speed<speed>.{json,md} go")
    p.add_argument("--retries", type=int, default=2, help="reruns of an episode whose bag the metrics refuse")
    p.add_argument("--torque-ramp", type=float, default=None,
                   help="franka_bridge's torque_ramp (N m per cycle; default: the profile's)")
    p.add_argument("--speed", type=float, default=SIMULATOR_SPEED,
                   help="robot time per wall time of the protocol simulator (panda_bringup.franky_sim_server)")
    args = p.parse_args(argv)
    from bags.reader import BagError
    from policy_node.evaluation import REACH_EVAL_SEED0

    os.environ.setdefault("MUJOCO_GL", "egl")
    seed0 = REACH_EVAL_SEED0 if args.seed0 is None else args.seed0
    seeds = [seed0 + i for i in range(args.episodes)]
    run_root = args.runs / time.strftime("%Y%m%d_%H%M%S")
    address = loopback_address()
    per, refused = [], []
    with franky_sim_server(address, run_root / "franky_sim.log", speed=args.speed):
        for seed in seeds:
            for attempt in range(1 + args.retries):
                out = run_root / f"seed{seed}" / f"try{attempt}"
                bag = out / "bag"
                params = episode_params(address, seed, speed=args.speed, torque_ramp=args.torque_ramp)
                report = run_franka_episode(params, out, bag, seed,
                                            episode_s=wall_seconds(args.speed))
                try:
                    figures = bag_figures(bag, out / "log" / "params.yaml", seed)
                except BagError as exc:
                    # A recording the metrics refuse (joint states lost by the best-effort recorder on
                    # the loaded machine): the episode is run again, and the refusal kept in the record.
                    refused.append({"seed": seed, "attempt": attempt, "why": str(exc), **report})
                    continue
                per.append({**report, **figures, "attempt": attempt})
                break
            else:
                raise RuntimeError(f"episode {seed}: every recording refused: {refused[-1]['why']}")
            print(json.dumps({k: per[-1][k] for k in ("seed", "success", "acc_cm", "ecv_pct", "ote_rad",
                                                       "commands_applied", "watchdog_trips") if k in per[-1]}),
                  flush=True)
    record = {
        "command": "python -m panda_bringup.franka_episode " + " ".join(sys.argv[1:] if argv is None else argv),
        "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
        "load_average": " ".join(f"{v:.2f}" for v in os.getloadavg()),
        "robot_speed": args.speed, "watchdog_s": SIMULATOR_WATCHDOG,
        "torque_ramp": episode_params("", 0, torque_ramp=args.torque_ramp)["franka_bridge"]["torque_ramp"],
        "franky_sim": {"per_episode": per, **summary(per), "refused_recordings": refused},
        "simulator": simulator_figures(seeds),
    }
    args.out.mkdir(parents=True, exist_ok=True)
    name = result_name(args.speed, args.torque_ramp)
    (args.out / f"{name}.json").write_text(json.dumps(record, indent=1, default=float) + "\n")
    (args.out / f"{name}.md").write_text(markdown(record))
    print(markdown(record))
    return 0


if __name__ == "__main__":
    sys.exit(main())
