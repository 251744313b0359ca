"""Decentralised CLAS execution through the ROS 2 graph (profile dual_lift_clas): real processes over DDS, lockstep.

One short episode (lift_bridge, a controller and a CLAS agent per arm) is run and observed, and the ROS
graph is inspected while it runs: each agent subscribes to its own arm's joint states and the pot's pose
and nothing else, and those come from the bridge alone; the pot moves as the same composition does
without DDS (clas.decentralised) on the same seed with the same held startup steps.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from panda_bringup.lift_episode import height_difference, ros_free, run_graph

pytestmark = pytest.mark.system

SEED = 10000
STEPS = 20  # policy steps (1 s of sim time) after the later agent's first action
# The barrier's timeout is the fallback for a dead agent; on a loaded host a live one may take longer
# than the profile's 0.5 s, and every such timeout is a policy step the episode misses.
PATIENT = {f"controller_{i}": {"policy_barrier_timeout": 10.0} for i in range(2)}
# Graph and ROS-free run the same arithmetic on the same numbers (float64 joint states over CDR, the
# float32 o_i and o_c), so they agree to float noise (measured: identical to 1e-5 m). What the graph may
# lose is a best-effort 1 kHz joint state: an agent then computes o_i's TCP pose from its step's own state
# instead of the state 1 ms before (clas.agent), about 1.5 mm of TCP motion at the policy's speeds, and the
# episodes drift apart by millimetres. 5 mm is far below the centimetres the pot moves in these steps and
# the 4 cm by which an action applied one step late (a bug this test caught) changed the height.
HEIGHT_TOLERANCE = 0.005  # m
STANDARD = {"/rosout", "/parameter_events"}
# The actuator-trained export: it moves the pot centimetres in these 20 steps (the profile's default, trained
# through the controllers, raises it slowly: 7 mm), so the comparison below compares motion, not rest.
POLICY = Path(__file__).resolve().parents[1] / "clas" / "policies" / "dual_lift" / "clas_seed0"


UNKNOWN = "_NODE_NAME_UNKNOWN_"  # rmw's name for an endpoint whose node this observer has not discovered yet


def _graph_view(node) -> dict | None:
    """What ROS's graph says about the running agents: their topics, and who publishes those they read.

    None while this observer's discovery is incomplete: an agent's node not known yet, or known without
    the action publication it has been seen to use, or a source whose node is not known yet. run_graph
    keeps the last complete view, taken just before the episode ends."""
    from rclpy.node import NodeNameNonExistentError

    known = {name for name, _ in node.get_node_names_and_namespaces()}
    view = {}
    for i in range(2):
        name = f"clas_agent_{i}"
        if name not in known:
            return None
        try:
            subs = {t for t, _ in node.get_subscriber_names_and_types_by_node(name, "/")}
            pubs = {t for t, _ in node.get_publisher_names_and_types_by_node(name, "/")} - STANDARD
        except NodeNameNonExistentError:
            return None
        sources = {t: sorted(info.node_name for info in node.get_publishers_info_by_topic(t)) for t in subs}
        if f"/arm_{i}/policy/action" not in pubs or not subs or any(UNKNOWN in s for s in sources.values()):
            return None
        view[name] = {"subscriptions": subs, "publications": pubs, "sources": sources}
    return view


@pytest.fixture(scope="module")
def lift_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("lift_graph")
    graph = run_graph(SEED, STEPS, out, timeout=300.0, policy_dir=POLICY, overrides=PATIENT, inspect=_graph_view)
    free = ros_free(SEED, STEPS, graph["hold_steps"], POLICY)
    return graph, free


def test_each_agent_subscribes_to_its_own_arm_and_the_pot_pose_only_as_published_by_the_bridge(lift_run):
    view = lift_run[0]["inspected"]
    for i in range(2):
        agent = view[f"clas_agent_{i}"]
        assert agent["subscriptions"] == {f"/arm_{i}/joint_states", "/pot/pose"}, agent
        assert agent["publications"] == {f"/arm_{i}/policy/action"}, agent
        assert agent["sources"] == {f"/arm_{i}/joint_states": ["lift_bridge"], "/pot/pose": ["lift_bridge"]}, agent


def test_each_agent_acts_once_per_50_ms_of_sim_time_on_the_states_it_reads(lift_run):
    graph = lift_run[0]
    for i, stamps in enumerate(graph["action_stamps_ms"]):
        # Every action carries the stamp of the joint state starting its policy step, one per step from the
        # agent's first (the observer may have missed the first few while it was being discovered).
        assert stamps[0] >= graph["hold_steps"][i] * 50 and stamps[0] % 50 == 0, (i, stamps[:3])
        assert stamps == list(range(stamps[0], stamps[0] + 50 * len(stamps), 50)), (i, stamps)
        assert len(stamps) >= STEPS


def test_the_graph_moves_the_pot_as_the_same_policy_does_without_ros(lift_run):
    graph, free = lift_run
    assert graph["on_time"], f"an action missed its step (policy barrier: {graph['barrier']})"
    heights = np.array(graph["pot_height"])  # NaN where the observer had not discovered the bridge yet
    moved = np.nanmax(heights) - np.nanmin(heights)
    assert moved > 0.02, f"the pot moved {moved:.4f} m only: the episode shows nothing"
    difference = height_difference(graph["pot_height_sampled"], free["pot_height"])
    if difference >= HEIGHT_TOLERANCE:  # what a failure needs to be understood (it has happened under CI load)
        gaps = [round(abs(a - b), 4) for a, b in zip(graph["pot_height_sampled"], free["pot_height"], strict=True)]
        pytest.fail(f"pot heights {difference:.4f} m apart (tolerance {HEIGHT_TOLERANCE} m); per step {gaps}; "
                    f"pose samples missing {graph['missing_samples']}, first actions at steps {graph['hold_steps']}, "
                    f"barrier {graph['barrier']}, logs in {graph['log_dir']}")
    assert not free["unstable"] and all(math.isfinite(h) for h in free["pot_height"])
