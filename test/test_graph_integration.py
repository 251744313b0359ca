"""Topic-level integration: the reach and push graphs as real processes over DDS, on lockstep sim time."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from panda_common import topics
from test_graph_support import Observer, policy_path, running_graph, seq_rate, sim_rate, stamp

pytestmark = pytest.mark.system

# Seed 2's goal is reached (1.0 cm) by the reach JV policy in the ROS-free evaluation
# (PandaEnv reach, nominal, episode_seed 2); the episode is 200 policy steps = 3.33 s.
REACH_SEED = 2
EPISODE = 200 / 60.0
# The push graph test runs one whole episode (400 policy steps = 6.67 s) with the tracker in the
# loop, the controller's safety layer on or off as the policy was trained (its policy.json).
PUSH_SEED = 2
PUSH_EPISODE = 400 / 60.0
# The lockstep barrier's and the policy's latent wait are wall-clock fallbacks for a dead node (the
# fault tests use the profiles' values); a live node starved of CPU on a loaded host takes longer
# than the profiles' fractions of a second, and each such timeout is a policy step missed. These
# tests are about what the graph computes, so they wait for a live node as long as it takes.
PATIENT = {"controller": {"policy_barrier_timeout": 10.0}}
PATIENT_POLICY = {"latent_wait_timeout": 5.0}


def _types(observer: Observer) -> dict[str, str]:
    return {name: types[0] for name, types in observer.node.get_topic_names_and_types()}


@pytest.fixture(scope="module")
def reach_run(tmp_path_factory):
    """One reach episode through the graph (camera on), observed; shared by the tests below."""
    tmp_path = tmp_path_factory.mktemp("reach_graph")
    overrides = {**PATIENT, "sim_bridge": {"camera_rate": 30.0}, "policy": {"policy_path": str(policy_path("reach"))}}
    watched = [topics.JOINT_STATES, topics.POLICY_ACTION, topics.CAMERA_IMAGE, topics.GOAL,
               topics.GT_EE_POSE, topics.CONTROLLER_STATE]
    observer = Observer(watched)
    try:
        with running_graph(tmp_path, "reach", overrides, seed=REACH_SEED) as launcher:
            matched = observer.discover()
            first_action = observer.first_action(timeout=90)
            end = first_action + EPISODE
            assert observer.wait_sim(end + 0.05, timeout=120), f"sim time stuck at {observer.now():.3f} s"
            running = set(launcher.running)
            found = _types(observer)
    finally:
        observer.close()
    return {"observer": observer, "first_action": first_action, "end": end, "running": running, "found": found,
            "window": (max(first_action + 0.5, matched), end)}


def test_reach_graph_publishes_every_topic_with_its_type(reach_run):
    assert reach_run["running"] == {"sim_bridge", "controller", "policy"}
    found = reach_run["found"]
    for topic in (topics.JOINT_STATES, topics.TORQUE_COMMAND, topics.CAMERA_IMAGE, topics.CAMERA_INFO,
                  topics.CLOCK_TOPIC, topics.BRIDGE_STATUS, topics.GOAL, topics.POLICY_ACTION,
                  topics.CONTROLLER_STATE, topics.GT_EE_POSE):
        assert found.get(topic.name) == topic.type, f"{topic.name}: {found.get(topic.name)}"
    actions = [m for _, _, m in reach_run["observer"].get(topics.POLICY_ACTION)]
    assert actions and all(m.action_space == "JV" and len(m.data) == 7 for m in actions)


def test_reach_graph_sensor_rates_in_sim_time(reach_run):
    # Against simulated time: lockstep may run slower than real time on a loaded machine.
    observer, (t0, t1) = reach_run["observer"], reach_run["window"]
    states = observer.get(topics.JOINT_STATES)
    # The lockstep bridge republishes a state it got no answer to; count each step once.
    unique = {stamp(m) for _, _, m in states if t0 <= stamp(m) < t1}
    assert len(unique) / (t1 - t0) == pytest.approx(1000.0, rel=0.1)
    assert sim_rate(observer.get(topics.CAMERA_IMAGE), t0, t1) == pytest.approx(30.0, rel=0.15)


def test_reach_graph_actions_at_60_hz_of_sim_time(reach_run):
    # The controller's lockstep policy barrier holds sim time at each policy step until its action.
    observer, (t0, t1) = reach_run["observer"], reach_run["window"]
    assert seq_rate(observer.get(topics.POLICY_ACTION), t0, t1) == pytest.approx(60.0, rel=0.05)


def test_reach_graph_episode_reaches_the_goal(reach_run):
    observer, end = reach_run["observer"], reach_run["end"]
    goal = observer.get(topics.GOAL)[-1][2].point
    ee = [(stamp(m), m.pose.position) for _, _, m in observer.get(topics.GT_EE_POSE)]
    final = min(ee, key=lambda e: abs(e[0] - end))[1]
    distance = np.linalg.norm([final.x - goal.x, final.y - goal.y, final.z - goal.z])
    assert distance < 0.05, f"TCP {distance * 100:.1f} cm from the goal after one episode"


def test_push_graph_pushes_the_box_to_its_goal_with_the_tracker_in_the_loop(tmp_path):
    path = policy_path("push")
    trained_with_safety = bool(json.loads(path.with_name("policy.json").read_text()).get("safety_layer", False))
    overrides = {"policy": {"policy_path": str(path), "object_source": "tracker"},
                 "controller": {**PATIENT["controller"], "safety_layer": trained_with_safety}}
    watched = [topics.CAMERA_IMAGE, topics.TRACKED_OBJECT, topics.OBJECT_POSITION, topics.POLICY_ACTION,
               topics.GT_OBJECT_POSE, topics.GOAL]
    observer = Observer(watched)
    try:
        with running_graph(tmp_path, "push", overrides, seed=PUSH_SEED) as launcher:
            matched = observer.discover()
            first_action = observer.first_action(timeout=120)
            end = first_action + PUSH_EPISODE
            assert observer.wait_sim(end + 0.05, timeout=180), f"sim time at {observer.now():.3f} s"
            assert set(launcher.running) == {"sim_bridge", "controller", "policy", "thor_tracker"}
            found = _types(observer)
    finally:
        observer.close()
    for topic in (topics.TRACKED_OBJECT, topics.OBJECT_POSITION, topics.GT_OBJECT_POSE):
        assert found.get(topic.name) == topic.type
    t0, t1 = max(first_action + 0.3, matched), end
    assert sim_rate(observer.get(topics.CAMERA_IMAGE), t0, t1) == pytest.approx(30.0, rel=0.15)
    assert sim_rate(observer.get(topics.OBJECT_POSITION), t0, t1) == pytest.approx(30.0, rel=0.2)
    action_rate = seq_rate(observer.get(topics.POLICY_ACTION), t0, t1)
    # The tracker follows the box: its table-plane position against the ground truth.
    truth = [(stamp(m), m.pose.position) for _, _, m in observer.get(topics.GT_OBJECT_POSE)]
    errors = []
    for _, _, m in observer.get(topics.OBJECT_POSITION):
        t = stamp(m)
        p = min(truth, key=lambda e: abs(e[0] - t))[1]
        errors.append(np.hypot(m.point.x - p.x, m.point.y - p.y))
    assert np.median(errors) < 0.02, f"tracker median error {np.median(errors) * 100:.1f} cm"
    assert action_rate == pytest.approx(60.0, rel=0.05), "the lockstep policy barrier keeps the policy at 60 Hz"
    # Success as in training: the box centre within 5 cm of its goal on the table plane.
    goal = observer.get(topics.GOAL)[-1][2].point
    final = min(truth, key=lambda e: abs(e[0] - end))[1]
    start = truth[0][1]
    distance = np.hypot(final.x - goal.x, final.y - goal.y)
    assert distance < 0.05, (f"box {distance * 100:.1f} cm from its goal after one episode "
                             f"(it started {np.hypot(start.x - goal.x, start.y - goal.y) * 100:.1f} cm away)")


from policy_node.obstacle.runtime import DEFAULT_POLICY as DEFAULT_OBSTACLE_POLICY  # noqa: E402

# The shipped obstacle policy (the graph's default) and a held-out episode it reaches ROS-free.
OBSTACLE_POLICY = DEFAULT_OBSTACLE_POLICY
OBSTACLE_SEED = 1_000_001


def _ros_free_obstacle_episode(policy: Path, seed: int) -> dict:
    """The obstacle policy's episode ``seed`` in PandaObstacle-v0: what the graph must reproduce."""
    from stable_baselines3 import TD3

    from policy_node.obstacle.env import PandaObstacleEnv
    from policy_node.obstacle.runtime import deployment_requirements, read_manifest

    needs = deployment_requirements(policy)
    env = PandaObstacleEnv(n_obstacles=1, baseline=needs["controller"]["rmp_baseline"], seed=0,
                           encoder_weights=needs["vae_encoder"]["weights_path"],
                           controller_config=read_manifest(policy)["controller"])
    model = TD3.load(policy, device="cpu")
    tcp, actions, times = [], [], []
    try:
        obs, _ = env.reset(options={"episode_seed": seed})
        for k in range(env.max_episode_steps):
            tcp.append(env.sim.tcp_position())
            times.append(env.sim.time)
            actions.append(model.predict(obs, deterministic=True)[0])
            obs, _, terminated, truncated, info = env.step(actions[-1])
            if terminated or truncated:
                break
    finally:
        env.close()
    return {"tcp": np.array(tcp), "actions": np.array(actions), "times": np.array(times), "steps": k + 1,
            "collision": info["collision"], "success": info["is_success"], "success_step": info["success_step"],
            "goal": env.sim.goal}


def test_obstacle_graph_reaches_the_goal_past_the_obstacle_as_the_ros_free_episode_does(tmp_path):
    """The deployed obstacle graph (sim_bridge -> vae_encoder -> policy -> controller, RMP space) on
    lockstep sim time replays the ROS-free episode: the same actions, the same TCP path, the goal
    reached and held without touching the obstacle."""
    expected = _ros_free_obstacle_episode(OBSTACLE_POLICY, OBSTACLE_SEED)
    assert expected["success"] and not expected["collision"], "the chosen episode must succeed ROS-free"
    watched = [topics.CAMERA_IMAGE, topics.LATENT_STATE, topics.POLICY_ACTION, topics.GT_EE_POSE, topics.GOAL,
               topics.EPISODE_EVENTS]
    observer = Observer(watched)
    episode = expected["steps"] / 60.0
    # Ground truth at 1 kHz: the TCP at every policy step start.
    overrides = {**PATIENT, "policy": {"policy_path": str(OBSTACLE_POLICY), **PATIENT_POLICY},
                 "sim_bridge": {"ground_truth_rate": 1000.0}}
    try:
        with running_graph(tmp_path, "obstacle", overrides, seed=OBSTACLE_SEED) as launcher:
            matched = observer.discover()
            first_action = observer.first_action(timeout=120)
            horizon = first_action + episode + 0.3
            assert observer.wait_sim(horizon, timeout=300), f"sim time at {observer.now():.3f} s"
            assert set(launcher.running) == {"sim_bridge", "controller", "vae_encoder", "policy"}
            found = _types(observer)
    finally:
        observer.close()
    for topic in (topics.LATENT_STATE, topics.POLICY_ACTION, topics.CAMERA_IMAGE, topics.EPISODE_EVENTS):
        assert found.get(topic.name) == topic.type, f"{topic.name}: {found.get(topic.name)}"
    t0, t1 = max(first_action + 0.1, matched), horizon - 0.1
    # One latent per camera image, stamped like its image, at the camera's 30 Hz of sim time.
    images = {stamp(m) for _, _, m in observer.get(topics.CAMERA_IMAGE)}
    latents = [m for _, _, m in observer.get(topics.LATENT_STATE) if t0 <= stamp(m) < t1]
    assert latents and all(stamp(m) in images and len(m.mean) == 16 for m in latents)
    assert sim_rate(observer.get(topics.LATENT_STATE), t0, t1) == pytest.approx(30.0, rel=0.15)
    actions = {round(stamp(m) * 1000): m for _, _, m in observer.get(topics.POLICY_ACTION)}
    assert all(m.action_space == "RMP" and len(m.data) == 7 for m in actions.values())
    assert seq_rate(observer.get(topics.POLICY_ACTION), t0, t1) == pytest.approx(60.0, rel=0.05)
    # The episode starts where the 60 Hz policy grid and the 30 Hz camera grid restart (every
    # 100 ms), and every action lies on the training grid from there: step k at floor(k 1000 / 60) ms.
    start = round(first_action * 1000)
    assert start % 100 == 0, first_action
    steps = [start + round(t * 1000) for t in expected["times"]]
    missing = [n for n in steps if n not in actions]
    assert not missing, f"no action stamped at {missing[:5]} ms (of {len(steps)} steps)"
    graph_actions = np.array([actions[n].data for n in steps])
    # The same inputs give the same actions: the graph replays the episode, not just resembles it.
    worst = np.abs(graph_actions - expected["actions"]).max(axis=1)
    assert worst.max() < 1e-4, f"actions part at step {int(np.argmax(worst > 1e-4))}: {worst.max():.4f}"
    ee = {round(stamp(m) * 1000): np.array([m.pose.position.x, m.pose.position.y, m.pose.position.z])
          for _, _, m in observer.get(topics.GT_EE_POSE)}
    path = np.array([ee[n] for n in steps if n in ee])
    assert len(path) > 0.9 * len(steps)
    deviation = np.linalg.norm(path - expected["tcp"][[i for i, n in enumerate(steps) if n in ee]], axis=1)
    assert deviation.max() < 1e-3, f"graph TCP path {deviation.max() * 100:.2f} cm from the ROS-free one"
    # The outcome, from the graph's own topics: the TCP within 5 cm of the goal at the end of each
    # of the 30 policy steps (0.5 s, the env's success) that completed the hold ROS-free, and no
    # obstacle contact in the whole episode (the env goes on after the hold; a later contact fails it).
    from panda_common.sim_clock import boundary
    goal = np.array([(m.point.x, m.point.y, m.point.z) for _, _, m in observer.get(topics.GOAL)][-1])
    ends = [start + boundary(k + 1, 60) for k in range(expected["success_step"])][-30:]
    held = [np.linalg.norm(ee[n] - goal) for n in ends if n in ee]
    assert len(held) > 25 and max(held) < 0.05, f"TCP up to {max(held) * 100:.1f} cm from the goal during the hold"
    last = start + boundary(expected["steps"], 60)
    contacts = [m for _, _, m in observer.get(topics.EPISODE_EVENTS)
                if m.event == "obstacle_collision" and stamp(m) <= last / 1000]
    assert not contacts, contacts[0].detail
