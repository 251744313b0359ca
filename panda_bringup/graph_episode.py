"""One recorded episode through the node graph: start a profile, wait for the episode, stop, keep the bag.

Used by the main job (:mod:`panda_bringup.demo`) and the sim-to-real study
(:mod:`panda_bringup.study`). The episode's clock starts at the policy's first action
and ends ``episode_s`` seconds of simulated time later; the graph is then
shut down cleanly, so the recorder finalizes the bag.
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any


def run_graph_episode(profile: str, params: dict[str, Any], out: Path, bag: Path, seed: int,
                      sim_profile: str, episode_s: float, timeout: float, progress: bool = True,
                      desc: str = "episode", mode: str | None = None) -> None:
    """Run ``profile`` with ``params`` ({node: {param: value}}, a whole params file) for one episode.

    Raises RuntimeError when a node dies or the episode does not finish within ``timeout`` wall seconds.
    """
    from tqdm import tqdm

    from msg_defs.msg import PolicyAction
    from rosgraph_msgs.msg import Clock
    from panda_common import topics
    from panda_common.messages import stamp_s
    from panda_bringup.graph_cli import build_launcher
    from panda_bringup.graph_observer import GraphObserver
    from panda_bringup.graph_profiles import write_params

    params_file = write_params(params, out / f"graph_{profile}.yaml")
    launcher = build_launcher(argparse.Namespace(
        profile=profile, params=params_file, on_exit="stop", max_restarts=0, seed=seed,
        sim_profile=sim_profile, record=bag, log_dir=out / "log", without=(), mode=mode), echo=None)
    observer = GraphObserver("graph_episode_progress")
    node = observer.node
    state: dict[str, float | None] = {"now": 0.0, "first_action": None}
    node.create_subscription(Clock, topics.CLOCK_TOPIC.name,
                             lambda m: state.update(now=stamp_s(m.clock)),
                             topics.qos_for(topics.CLOCK_TOPIC))
    node.create_subscription(
        PolicyAction, topics.POLICY_ACTION.name,
        lambda m: state["first_action"] is None and state.update(
            first_action=stamp_s(m.header.stamp)),
        topics.qos_for(topics.POLICY_ACTION))
    try:
        with tqdm(total=round(episode_s, 2), unit="s sim", desc=desc, dynamic_ncols=True, mininterval=1.0,
                  disable=not progress) as bar:
            bar.set_postfix_str("starting the graph")

            def done() -> bool:
                if state["first_action"] is None:
                    return False
                elapsed = min(episode_s, state["now"] - state["first_action"])
                bar.set_postfix_str(f"sim time {state['now']:.2f} s", refresh=False)
                bar.update(round(max(elapsed, 0.0), 2) - bar.n)  # redraws at most once a second
                return elapsed >= episode_s

            observer.run(launcher, done, timeout, period=0.1)
        time.sleep(1.5)  # let the recorder take in the last messages before it is stopped
    finally:
        observer.close(launcher)
