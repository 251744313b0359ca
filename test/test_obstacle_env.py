"""The obstacle-avoidance env: Eq. 7.5 on hand-computed and scripted states, termination,
success hold, observation layout and the 30 Hz camera latent."""
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from policy_node.obstacle.env import PandaObstacleEnv
from policy_node.obstacle.latent import fresh_encoder
from panda_common.tasks.obstacle_rewards import obstacle_reward

pytestmark = pytest.mark.unit

ENCODER = fresh_encoder()


def test_reward_terms_hand_computed():
    tcp, goal = np.array([0.5, 0.1, 0.3]), np.array([0.5, 0.1, 0.6])  # 0.3 m apart
    a = np.array([0.3, 0.0, 0.4, 0, 0, 0, 0])  # |a| = 0.5
    r, t = obstacle_reward(tcp, goal, a, collided=False, at_goal=False)
    assert t == pytest.approx({"collide": 0.0, "goal": 0.0, "dist": -1.6 * 0.3 + 0.75, "control": -0.025})
    assert r == pytest.approx(0.27 - 0.025)
    r, t = obstacle_reward(tcp, goal, a, collided=True, at_goal=False)
    assert r == pytest.approx(-10 + 0.27 - 0.025)
    r, _ = obstacle_reward(goal + [0.01, 0, 0], goal, np.zeros(7), collided=False, at_goal=True)
    assert r == pytest.approx(5 - 0.016 + 0.75)


def test_gymnasium_api():
    env = PandaObstacleEnv(seed=0, encoder=ENCODER, max_episode_steps=10)
    check_env(env, skip_render_check=True)
    env.close()


@pytest.mark.parametrize("n", [1, 2, 3])
def test_every_obstacle_count_places_that_many_obstacles_with_one_observation_layout(n):
    env = PandaObstacleEnv(n_obstacles=n, seed=0, encoder=ENCODER, max_episode_steps=5)
    obs, _ = env.reset(seed=4)
    assert len(env.sim.obstacles()) == n and obs.shape == env.observation_space.shape
    env.close()


def _place_goal_at_tcp(env, offset=(0.0, 0.0, 0.0)):
    goal = env.sim.tcp_position() + np.asarray(offset)
    env.sim.episode.goal = goal.copy()
    env.controller.set_goal(goal)
    return goal


def test_goal_reward_hold_and_success_on_a_scripted_state():
    """VL tree, a = 0: the arm stays still; with the goal put 2 cm from the TCP every step pays
    5 + r_dist; success is recorded when the hold completes, and the episode goes on to its limit."""
    env = PandaObstacleEnv(seed=0, baseline=False, encoder=ENCODER, hold_steps=4, max_episode_steps=7)
    env.reset(options={"episode_seed": 11})
    _place_goal_at_tcp(env, (0.02, 0.0, 0.0))
    for k in range(1, 8):
        _, r, terminated, truncated, info = env.step(np.zeros(7))
        assert r == pytest.approx(5 - 1.6 * info["distance"] + 0.75)
        assert info["distance"] == pytest.approx(0.02, abs=2e-3)
        assert not terminated and truncated == (k == 7)
    assert info["is_success"] and info["success_step"] == 4 and not info["collision"]


def test_holding_the_goal_outearns_drifting_in_and_out_of_it():
    """Reaching the goal no longer ends the episode, so the committed failure mode (an RPL policy
    circling the 5 cm ball for the whole episode out-earned its successes) cannot pay: a step
    inside the ball pays more than any step outside it, whatever the distances and actions."""
    rng = np.random.default_rng(0)
    goal = np.zeros(3)
    worst_inside, best_outside = np.inf, -np.inf
    for _ in range(2000):
        d_in, d_out = rng.uniform(0.0, 0.05 - 1e-9), rng.uniform(0.05, 1.5)
        a = rng.uniform(-1, 1, 7) * (1 if rng.random() < 0.5 else 0)
        direction = rng.normal(size=3)
        direction /= np.linalg.norm(direction)
        worst_inside = min(worst_inside, obstacle_reward(d_in * direction, goal, np.sign(a + 1e-12), False, True)[0])
        best_outside = max(best_outside, obstacle_reward(d_out * direction, goal, np.zeros(7), False, False)[0])
    assert worst_inside > 5.5 > 0.68 > best_outside
    # Episodes of the same length (300 steps) with the same approach (40 steps at 30 cm): held
    # from step 40 at the ball's edge against drifting in and out (at the centre, 10 steps in,
    # 10 out just past the edge) -- the drifting episode's best case.
    def ret(distances, inside):
        return sum(obstacle_reward(np.array([d, 0, 0]), goal, np.zeros(7), False, i)[0]
                   for d, i in zip(distances, inside))
    approach = [0.3] * 40
    held = ret(approach + [0.0499] * 260, [False] * 40 + [True] * 260)
    drift_d = approach + [0.0 if (k // 10) % 2 == 0 else 0.0501 for k in range(260)]
    drifting = ret(drift_d, [False] * 40 + [d < 0.05 for d in drift_d[40:]])
    assert held > drifting + 100


def test_time_limit_truncates_without_success():
    env = PandaObstacleEnv(seed=0, baseline=False, encoder=ENCODER, max_episode_steps=3)
    env.reset(options={"episode_seed": 3})
    a = np.full(7, 0.2)
    for k in range(3):
        _, r, terminated, truncated, info = env.step(a)
        assert r == pytest.approx(-1.6 * info["distance"] + 0.75 - 0.05 * np.linalg.norm(a))
    assert truncated and not terminated and not info["is_success"]


def test_collision_gives_minus_10_and_ends_the_episode():
    """The baseline alone drives straight at the first obstacle, which lies on the start-goal line."""
    env = PandaObstacleEnv(seed=0, baseline=True, encoder=ENCODER)
    env.reset(options={"episode_seed": 5})
    for _ in range(env.max_episode_steps):
        _, r, terminated, truncated, info = env.step(np.zeros(7))
        if terminated or truncated:
            break
    assert terminated and info["collision"] and not info["is_success"]
    assert env.sim.in_collision_with_obstacle()
    assert r == pytest.approx(-10 - 1.6 * info["distance"] + 0.75)


def test_observation_layout_and_latent_at_30_hz():
    env = PandaObstacleEnv(seed=0, encoder=ENCODER)
    obs, _ = env.reset(options={"episode_seed": 2})
    assert obs.shape == (39,) and env.obs_dim == 39
    x = obs[14:17] / 2.0 + np.array([0.5, 0.0, 0.3])
    assert np.allclose(x, env.sim.tcp_position(), atol=1e-4)
    assert np.allclose(obs[20:36], env.latent) and np.allclose(obs[36:39] / 2 + [0.5, 0, 0.3], env.sim.goal, atol=1e-6)
    latents = [env.latent]
    for _ in range(4):
        env.step(np.full(7, 0.5))
        latents.append(env.latent)
    # Rendered again after policy steps 2 and 4 (30 Hz), held after 1 and 3.
    assert np.array_equal(latents[1], latents[0]) and np.array_equal(latents[3], latents[2])
    assert not np.array_equal(latents[2], latents[1])


@pytest.mark.parametrize("limit", [True, False])
def test_torques_pass_the_robot_side_rate_limit_as_on_the_panda_and_in_the_graph(limit):
    env = PandaObstacleEnv(seed=0, baseline=False, encoder=ENCODER, robot_rate_limit=limit)
    applied = []
    step = env.sim.step
    env.sim.step = lambda tau: (applied.append(np.array(tau)), step(tau))
    env.reset(options={"episode_seed": 3})
    for k in range(20):  # full reactive displacements, reversed every step: large torque jumps
        env.step(np.full(7, 1.0 if k % 2 else -1.0))
    jumps = np.abs(np.diff(np.array(applied), axis=0)).max()
    if limit:  # TAU_RATE_MAX 1000 N m/s: 1 N m per 1 ms step
        assert jumps == pytest.approx(1.0)
    else:
        assert jumps > 2.0


def test_latent_source_replaces_the_camera_latent_and_checks_its_shape():
    renders = []
    env = PandaObstacleEnv(seed=0, encoder=ENCODER, latent_source=lambda k: np.full(16, 0.1 * k))
    render = env.sim.render
    env.sim.render = lambda *a, **kw: (renders.append(1), render(*a, **kw))[1]
    obs, _ = env.reset(options={"episode_seed": 2})
    assert np.allclose(obs[20:36], 0.0)  # frame 0
    for _ in range(2):
        obs, *_ = env.step(np.zeros(7))
    assert np.allclose(obs[20:36], 0.1) and not renders  # frame 1 after two policy steps (30 Hz); no image
    assert len(env.episode_latents) == 2
    env.latent_source = lambda k: np.zeros(3)
    with pytest.raises(ValueError, match="latent_source must give 16 values"):
        env.reset(options={"episode_seed": 2})
    env.close()


def test_invalid_settings_are_rejected():
    with pytest.raises(ValueError, match="camera_hz"):
        PandaObstacleEnv(encoder=ENCODER, camera_hz=25)
    with pytest.raises(ValueError):
        PandaObstacleEnv(encoder=ENCODER, hold_steps=0)
