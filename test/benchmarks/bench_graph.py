"""Benchmark (figures, not a test): the full push graph on this machine.

Real-time factor in lockstep (sim seconds per wall second), end-to-end latency from a camera frame
(its receipt) through the tracker's output for it and the first action sent after that output to
the first torque command after that action (wall time, as an observer process receives them), and
the CPU of each node (from /proc, user + system time, its child processes included) as a share of one
core and per simulated second (the cores a real-time factor of 1 would need).

    ./run.sh bench bench_graph [-- --policy model.zip --seconds 30]
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path[:0] = [str(ROOT), str(ROOT / "test")]
os.environ.setdefault("ROS_DOMAIN_ID", str(101 + os.getpid() % 100))
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
os.environ.setdefault("MUJOCO_GL", "egl")

from panda_common import topics  # noqa: E402
from panda_bringup.demo import EPISODE_S  # noqa: E402
from test_graph_support import Observer, running_graph, stamp  # noqa: E402


def cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def children(pid: int) -> list[int]:
    """The live child processes of ``pid`` (the sim bridge's renderer process)."""
    out: list[int] = []
    for task in Path(f"/proc/{pid}/task").glob("*"):
        try:
            out += [int(c) for c in (task / "children").read_text().split()]
        except OSError:
            pass
    return out


def tree_cpu_seconds(pid: int) -> dict[int, float]:
    """User + system seconds of ``pid`` and of each of its live descendants, by pid."""
    seen, todo = {}, [pid]
    while todo:
        p = todo.pop()
        try:
            seen[p] = cpu_seconds(p)
        except OSError:
            continue
        todo += children(p)
    return seen


def main() -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--policy", type=Path, default=None, help="push JV model.zip (default: the shipped one)")
    p.add_argument("--seconds", type=float, default=30.0, help="wall seconds measured after the first action")
    args = p.parse_args()
    from policy_node.policy_store import policy_dir
    policy = args.policy or policy_dir("push", "JV") / "model.zip"
    if not Path(policy).is_file():
        print(f"bench_graph: no push policy at {policy} (pass --policy)")
        return 1
    tmp = ROOT / "log" / "graph" / f"bench_{time.strftime('%Y%m%d_%H%M%S')}"
    observer = Observer([topics.CAMERA_IMAGE, topics.OBJECT_POSITION, topics.POLICY_ACTION,
                         topics.TORQUE_COMMAND])
    try:
        with running_graph(tmp, "push", {"controller": {"safety_layer": True},
                                         "policy": {"policy_path": str(Path(policy).resolve())}},
                           sim_profile="gap") as launcher:
            if not observer.wait_for(topics.POLICY_ACTION, 1, timeout=180):
                print("bench_graph: no action within 180 s; logs in", tmp)
                return 1
            pids = {name: run.proc.pid for name, run in launcher.running.items()}
            cpu0 = {n: tree_cpu_seconds(pid) for n, pid in pids.items()}
            sim0, wall0 = observer.now(), time.monotonic()
            time.sleep(args.seconds)
            sim1, wall1 = observer.now(), time.monotonic()
            cpu1 = {n: tree_cpu_seconds(pid) for n, pid in pids.items()}
    finally:
        observer.close()
    images = {stamp(m): w for _, w, m in observer.get(topics.CAMERA_IMAGE)}
    tracked = [(stamp(m), w) for _, w, m in observer.get(topics.OBJECT_POSITION)]
    actions = np.array([(stamp(m), w) for _, w, m in observer.get(topics.POLICY_ACTION)])
    torques = np.array([(stamp(m), w) for _, w, m in observer.get(topics.TORQUE_COMMAND)])
    # Only frames of the first episode: after it the policy may fall quiet (a box pushed off the
    # table, THOR lost), and a frame then waits for an action that is not coming.
    episode_end = actions[0, 0] + EPISODE_S
    wall_lat = []
    for t_img, w_track in tracked:
        if t_img not in images or not actions[0, 0] <= t_img <= episode_end:
            continue
        i = np.searchsorted(actions[:, 1], w_track)  # the first action sent after the tracker output
        if i >= len(actions):
            continue
        j = np.searchsorted(torques[:, 1], actions[i, 1])
        if j >= len(torques):
            continue
        # Wall time only: the controller stamps with its own (lagging) view of /clock.
        wall_lat.append(torques[j, 1] - images[t_img])
    wall = wall1 - wall0
    print(f"push graph on gap, safety layer on, {wall:.1f} s wall, load average {os.getloadavg()[0]:.1f}; "
          f"{len(actions)} actions, the last at sim {actions[-1, 0] - actions[0, 0]:.2f} s after the first")
    print(f"real-time factor (lockstep): {(sim1 - sim0) / wall:.3f}")
    if wall_lat:
        print(f"camera frame -> torque command: wall p50 {np.median(wall_lat) * 1e3:.1f} ms, "
              f"p95 {np.percentile(wall_lat, 95) * 1e3:.1f} ms ({len(wall_lat)} frames of the first "
              f"{EPISODE_S:.2f} s episode)")
    # CPU seconds per simulated second: how many cores the graph needs to run at a real-time factor of 1
    # (the share of one core at RTF 1), whatever the RTF it ran at. A process's children (the bridge's
    # renderer) are counted with it; one that started or ended within the window, from when it was seen.
    sim_s, total = sim1 - sim0, 0.0
    for name, pid in pids.items():
        own = cpu1[name].get(pid, 0.0) - cpu0[name].get(pid, 0.0)
        kids = sum(t - cpu0[name].get(k, 0.0) for k, t in cpu1[name].items() if k != pid)
        total += own + kids
        extra = f", of which its child processes {kids / sim_s:.2f}" if kids else ""
        print(f"CPU {name:13s} {100 * (own + kids) / wall:6.1f} % of one core; {(own + kids) / sim_s:.2f} CPU s per "
              f"simulated s{extra}")
    print(f"CPU all nodes   {total / sim_s:.2f} CPU s per simulated s: a real-time factor of 1 needs that many "
          f"cores at these per-step costs (this machine has {os.cpu_count()})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
