"""``PandaObstacle-v0``: reach a goal past 1 to 3 obstacles, seen through the beta-VAE, in the RMP space.

Simulator: :class:`sim_bridge.simulation.PandaSim` ``('obstacle', n_obstacles=1..3)`` behind the
robot side of :class:`sim_bridge.bridge_core.BridgeCore`, the sim bridge's own core: torques are
clamped and, with ``robot_rate_limit`` (default, as on the Panda and in the graph), rate-limited to
1000 N m/s, because a policy trained without it does not survive it: a VL policy trained on the
simulation stepped without that limit reached 60 % of 10 held-out episodes without it and 0 %
through it (every one in contact): its torques changed by up to 2.1 N m per 1 ms. The goal
is fixed (``OBSTACLE_GOAL``, as the thesis fixes it) and every reset re-samples the obstacles
(kind, size, pose, texture), the first one blocking the straight start-goal segment: on it
(``obstacle_layout="centred"``) or off it to a random side (``"offset"``, and twice the size:
``"offset_large"``; :mod:`sim_bridge.obstacles`). Action: the RMP space (:mod:`controller_node.rmp_space`, 7-D,
a in [-1, 1]^7 -> reactive displacement d_q = 0.5 a rad) with the goal attractor on
(``baseline=True``: residual policy learning, RPL) or off (vanilla learning, VL).

Observation s_r = [q, qd, x, xd, z, x_g] (:mod:`panda_common.tasks.obstacle_observation`, shared with the policy node; 39 values, scaled: q - Q_NEUTRAL (rad), qd / 2
(rad/s), 2 (x - c) with c = (0.5, 0, 0.3) m, 2 xd (m/s), z (16-D latent mean, tanh-bounded),
2 (x_g - c)). x, xd: TCP position and velocity from q, qd by the Panda model. x_g is an
addition to the thesis's s_r, constant while the scene fixes the goal; it keeps the policy's
input ready for a goal that moves (the thesis's high-level policy).

Camera: the scene camera renders 128x128 RGB at 30 Hz, every second policy step (and at
reset), and the encoder's latent mean is held in between; an image plus an encoding cost
several ms on this CPU, a third of a step's time.

Rates: policy 60 Hz, control 1 kHz (RMPflow re-evaluated at 120 Hz, see rmp_space: libfranka's
impedance gains oscillate at a 120 Hz hold where joints 1 and 3 align), physics 1 kHz
(:mod:`policy_node.timing`), stepped by :class:`policy_node.rollout.ControlLoop`.

Reward (Eq. 7.5, :mod:`panda_common.tasks.obstacle_rewards`) per policy step: -10 on a collision
(any arm/hand contact with an obstacle at any physics step of the policy step; the episode
then ends, ``terminated``), +5 while the TCP is within ``goal_radius`` (5 cm) of the goal,
r_dist = -1.6 |x - x_g| + 0.75, r_control = -0.05 |a|.
Ending: only a collision (``terminated``), the time limit ``max_episode_steps`` (300 = 5 s; Table
B.1: 400) or a physics fault (``truncated``) end an episode. Reaching the goal does not: an episode
that ended on success paid +5 only until the hold was complete, so a policy drifting in and out of
the goal ball for the whole episode earned more than one that held it (the shipped RPL policy's
two "failures" returned more than its successes). Now every step inside the ball pays at least
5 + 0.67 - 0.05 sqrt(7) = 5.54 and every step outside at most 0.67, so holding the goal for the rest of the
episode is what maximises the return (``test_obstacle_env``).
Success (``info["is_success"]``, reported at the episode's end): the TCP stayed within ``goal_radius``
for ``hold_steps`` consecutive steps (30 = 0.5 s) and the episode had no collision;
``info["success_step"]`` is the policy step at which the hold was first complete (None if never). The
thesis holds 5 s; our episode is 5 s long, so its hold could never complete: 0.5 s is the deviation.
``info["near_goal"]``: the final TCP within 7 cm (the thesis's "near goal").

Latent ablation (evaluation only): ``latent_source`` replaces the encoder's latent of camera frame k
of the episode by ``latent_source(k)`` (e.g. zeros, or another episode's latents,
:mod:`policy_node.obstacle.evaluation`); the camera is then not rendered at all.
"""
from __future__ import annotations

from typing import TYPE_CHECKING, Any
from collections.abc import Callable

import gymnasium as gym
import numpy as np

from controller_node.spaces import RMP_SPACE, make_controller
from policy_node.obstacle.latent import load_encoder
from panda_common.tasks.obstacle_observation import obstacle_observation, observation_dim
from policy_node.envs import episode_seed_of
from panda_common.tasks.obstacle_rewards import obstacle_reward
from policy_node.rollout import ControlLoop
from policy_node.timing import check_rates
from panda_common.panda_model import PandaKinematics
from sim_bridge.bridge_core import BridgeCore

if TYPE_CHECKING:
    from vae_encoder_node.encoder import LatentEncoder

GOAL_RADIUS = 0.05  # m
NEAR_GOAL_RADIUS = 0.07  # m
HOLD_STEPS = 30
MAX_EPISODE_STEPS = 300
CAMERA_HZ = 30
IMAGE_SIZE = 128


class PandaObstacleEnv(gym.Env):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 60}

    def __init__(self, n_obstacles: int = 1, baseline: bool = True, seed: int | None = None,
                 profile: str = "nominal", policy_hz: int = 60, control_hz: int = 1000,
                 camera_hz: int = CAMERA_HZ, max_episode_steps: int = MAX_EPISODE_STEPS,
                 hold_steps: int = HOLD_STEPS, goal_radius: float = GOAL_RADIUS,
                 encoder: LatentEncoder | None = None, encoder_weights: str | None = None, safety: bool = False,
                 render_mode: str | None = None, controller_config: dict | None = None,
                 robot_rate_limit: bool = True,
                 latent_source: Callable[[int], np.ndarray] | None = None,
                 obstacle_layout: str = "centred", obstacle_shapes: tuple[str, ...] | None = None) -> None:
        check_rates(policy_hz, control_hz)
        if camera_hz <= 0 or policy_hz % camera_hz:
            raise ValueError(f"camera_hz must divide policy_hz ({policy_hz}), got {camera_hz}")
        if hold_steps < 1 or max_episode_steps < 1 or not goal_radius > 0:
            raise ValueError("hold_steps, max_episode_steps and goal_radius must be positive")
        self.policy_hz, self.control_hz = int(policy_hz), int(control_hz)
        self.camera_every = self.policy_hz // int(camera_hz)
        self.max_episode_steps, self.hold_steps = int(max_episode_steps), int(hold_steps)
        self.goal_radius, self.baseline = float(goal_radius), bool(baseline)
        self.render_mode = render_mode
        self.robot_rate_limit = bool(robot_rate_limit)
        self.core = BridgeCore("obstacle", profile=profile, seed=0 if seed is None else int(seed),
                               n_obstacles=n_obstacles, torque_rate_limit=self.robot_rate_limit,
                               obstacle_layout=obstacle_layout, obstacle_shapes=obstacle_shapes)
        self.sim = self.core.sim
        self.controller = make_controller(RMP_SPACE, policy_dt=1.0 / policy_hz, safety=safety,
                                          rmp_baseline=self.baseline, **(controller_config or {}))
        if encoder is None:
            encoder, self.encoder_info = load_encoder(encoder_weights)
        else:
            self.encoder_info = {"weights": "given", "sha256": None}
        self.encoder = encoder
        self.latent_dim = int(encoder.latent_dim)
        self.kinematics = PandaKinematics()
        self.obs_dim = observation_dim(self.latent_dim)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (7,), dtype=np.float32)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (self.obs_dim,), dtype=np.float32)
        self.loop = ControlLoop(self.core, self.controller, self.control_hz, self.policy_hz)
        self._z = np.zeros(self.latent_dim)
        self._held = 0
        self._success_step: int | None = None
        self._frame = 0  # camera frames of this episode
        self.latent_source = latent_source
        self.episode_latents: list[np.ndarray] = []  # the latent of every camera frame of this episode
        # Called after every physics step (e.g. to record the arm's path: policy_node.obstacle.blind).
        self.physics_step_hook: Callable[[], None] | None = None
        if seed is not None:
            self.np_random, _ = gym.utils.seeding.np_random(int(seed))

    # --- gymnasium API -----------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        options = options or {}
        episode_seed = episode_seed_of(options, self.np_random)
        self.core.reset(seed=episode_seed)
        q, qd = self.sim.q, self.sim.qd
        self.loop.reset()
        self.controller.set_goal(self.sim.goal)
        self._held, self._success_step, self._frame = 0, None, 0
        self.episode_latents = []
        self._encode()
        return self._observation(q, qd), {"episode_seed": int(episode_seed),
                                          "obstacles": self.sim.obstacles()}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        sim = self.sim
        # A collision ends the step at its physics step: the episode ends there.
        a, collided = self.loop.step(action, stop=self._stop)
        q, qd = sim.q, sim.qd
        tcp, goal = sim.tcp_position(), sim.goal
        distance = float(np.linalg.norm(tcp - goal))
        at_goal = distance < self.goal_radius and not collided
        self._held = self._held + 1 if at_goal else 0
        reward, terms = obstacle_reward(tcp, goal, a, collided, at_goal)
        if self._held >= self.hold_steps and self._success_step is None:
            self._success_step = self.loop.k
        terminated = collided
        fault = self.core.sim.fault  # a physics fault ends the episode, truncated (policy_node.envs)
        truncated = not terminated and (self.loop.k >= self.max_episode_steps or fault is not None)
        info: dict[str, Any] = {"distance": distance, "terms": terms, "collision": collided}
        if fault is not None:
            info["physics_fault"] = fault.describe()
        if terminated or truncated:
            info.update(is_success=bool(self._success_step is not None and not collided),
                        success_step=self._success_step,
                        near_goal=bool(not collided and distance < NEAR_GOAL_RADIUS))
        if self.loop.k % self.camera_every == 0 and not terminated:
            self._encode()
        return self._observation(q, qd), reward, terminated, truncated, info

    def render(self) -> np.ndarray | None:
        if self.render_mode == "rgb_array":
            return self.sim.render(IMAGE_SIZE, IMAGE_SIZE)
        return None

    def close(self) -> None:
        self.sim.close()

    # --- helpers -----------------------------------------------------------------------
    def _stop(self) -> bool:
        if self.physics_step_hook is not None:
            self.physics_step_hook()
        return self.core.touching_obstacle

    @property
    def latent(self) -> np.ndarray:
        return self._z.copy()

    def _encode(self) -> None:
        if self.latent_source is not None:
            z = np.asarray(self.latent_source(self._frame), dtype=float)
            if z.shape != (self.latent_dim,):
                raise ValueError(f"latent_source must give {self.latent_dim} values, got shape {z.shape}")
            self._z = z
        else:
            image = self.sim.render(IMAGE_SIZE, IMAGE_SIZE)
            self._z = np.asarray(self.encoder.encode(image)[0], dtype=float)
        self.episode_latents.append(self._z.copy())
        self._frame += 1

    def _observation(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        return obstacle_observation(self.kinematics, q, qd, self._z, self.sim.goal)


def register_envs() -> None:
    if "PandaObstacle-v0" not in gym.registry:
        gym.register(id="PandaObstacle-v0", entry_point="policy_node.obstacle.env:PandaObstacleEnv")


register_envs()
