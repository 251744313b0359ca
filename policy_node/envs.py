"""Gymnasium environments ``PandaReach-v0`` and ``PandaPush-v0`` on the simulation core.

The simulator is :class:`sim_bridge.bridge_core.BridgeCore`, the very core of
the sim bridge node: :class:`~sim_bridge.simulation.PandaSim` (1 ms physics, the
robot adds g(q)) behind the robot side (:class:`~sim_bridge.robot_side.RobotSide`:
torque clamp and, with ``robot_rate_limit``, the real Panda's 1000 N m/s
torque-rate limit at every 1 ms step). The action space one of
:data:`controller_node.action_spaces.ACTION_SPACES` through ``make_controller``
(the very implementation of the controller node), the observation
:class:`panda_common.tasks.observation.ObservationBuilder` (the one of the policy
node), the reward :mod:`panda_common.tasks.rewards` (thesis B.1).

Rates: the policy acts at ``policy_hz`` (60), the controller computes torques
at ``control_hz`` (240 by default; up to 1000, the robot's rate), the
physics runs at 1 kHz; see :mod:`policy_node.timing` for the exact split, and
:class:`policy_node.rollout.ControlLoop` (the loop the bag tools replay on) for a step.
The safety layer (low-pass, rate limiter) is off in training, as in the thesis
(it breaks the Markov property); ``safety=True`` turns it on for evaluation.
The robot's torque-rate limit follows ``safety`` unless ``robot_rate_limit`` is
given: on the robot the safety layer smooths the targets so that the torques
stay within 1000 N m/s; without it, the impedance law's torque jumps at every
new JV target (D Δqd ≈ 50 N m) are slewed over tens of ms, and the slewed loop
is unstable (measured: random exploration actions drove joints to 40-65 rad/s
with the limit, 2.4 rad/s without it). Training as in the thesis, deployed
with both, is what ``policy_eval --safety`` measures.

The thesis runs its simulated controller at 120 Hz; here the explicit
impedance law held for 8.3 ms is unstable in low postures: with the hand near
the table (shoulder joint 2 near 0) joints 1 and 3 turn against each other, a
mode of little inertia, and D dt / I exceeds the discrete-time bound of 2
(measured: zero action from the push start posture, joints 1 and 3 at 3 rad/s
within 1 s at 120 Hz, still at 240 Hz and above). Training therefore runs the
controller at 240 Hz (``DEFAULT_CONTROL_HZ``); the robot runs it at 1 kHz.

Joint velocity spaces act within ``velocity_scale`` x QD_MAX (the controller
default, 0.5: the thesis tuned "velocity limits that allow for safe transfer";
at 1.0 the JV reach policy went from 96 % to 0 % success once the safety layer
filtered its targets, at 0.5 the same network kept 89 %).

Profiles: ``nominal`` (training) and ``gap`` (:mod:`sim_bridge.profiles`).
``nominal_rotor`` is the name the first runs of this study recorded: nominal
plus a rotor armature of 0.1 kg m^2 on every joint, made here before
sim_bridge's ``nominal`` gained exactly that armature (commit ca09547); it now
resolves to ``nominal``, the same physics.

Episodes: a time limit (``truncated``); a push episode also ends
(``terminated``, a failure, ``info["box_lost"]``) when the box leaves the table
top (``BOX_AREA_LOW``..``BOX_AREA_HIGH`` in x, y; below the table or lifted
above ``BOX_MAX_HEIGHT``) or moves faster than ``BOX_MAX_SPEED``. The latter is
no push a Panda can give a box: it happens when the hand pins the box against
the table and the soft contact gives way (measured: 3,400 m/s, the box flung
15 m), so the episode stops rather than learn from an exploded scene. As every
step's reward is positive, losing the rest of the episode is the penalty.
``max_episode_steps`` defaults to 200 for reach (3.3 s; the arm needs < 2 s)
and 400 for push (6.7 s; our choice: chapter 6 gives no episode length, and Table B.1's
400 is chapter 7's TD3 table, docs/deviations.md).
Success, checked on the final step (``info["is_success"]``):
reach: TCP within ``success_radius`` (5 cm) of the goal;
push: box centre within ``success_radius`` (5 cm, on the table plane) of its goal.
Push domain randomization: box mass 0.2–0.6 kg, friction 0.3–0.8, yaw ±45°,
sampled per episode by the simulator's reset.

``robot_model``: ``panda`` (default) or ``fr3`` (reach only: the simulated FR3 of
:mod:`panda_common.fr3_model`, with the FR3's limits in the controller and the observation).

``reset(options=...)``: ``{"episode_seed": s}`` replays the simulator's
episode ``s``; ``{"goal": xyz}`` (reach) sets the goal, for the evaluation grid.
"""
from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from controller_node.spaces import ACTION_SPACES, make_controller
from panda_common.tasks import rewards
from panda_common.tasks.observation import OBSERVATION_BOUND, ObservationBuilder, ObservationSpec, box_yaw
from policy_node.rollout import ControlLoop
from policy_node.timing import DEFAULT_CONTROL_HZ, check_rates
from sim_bridge.bridge_core import BridgeCore
from sim_bridge.profiles import DynamicsProfile, profile_by_name

SUCCESS_RADIUS = 0.05  # m
DEFAULT_EPISODE_STEPS = {"reach": 200, "push": 400}
TRAINING_PROFILE = "nominal"
# The table top (sim_bridge/mjcf/common.xml: x -0.2..1.0, y -0.75..0.75 m) and limits on the box.
BOX_AREA_LOW = np.array([-0.2, -0.75])
BOX_AREA_HIGH = np.array([1.0, 0.75])
BOX_MAX_HEIGHT = 0.25  # m, box centre
BOX_MAX_SPEED = 3.0  # m/s
LEGACY_PROFILES = {"nominal_rotor": "nominal"}


def resolve_profile(name: str) -> DynamicsProfile:
    """A simulator profile by name, the legacy ``nominal_rotor`` included (see the module notes)."""
    return profile_by_name(LEGACY_PROFILES.get(name, name))


class PandaEnv(gym.Env):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 60}

    def __init__(self, task: str = "reach", action_space: str = "JV", control_hz: int = DEFAULT_CONTROL_HZ,
                 policy_hz: int = 60, profile: str = TRAINING_PROFILE, seed: int | None = None,
                 max_episode_steps: int | None = None, safety: bool = False,
                 box_orientation: bool = False, success_radius: float = SUCCESS_RADIUS,
                 reward_weights: rewards.RewardWeights | None = None,
                 render_mode: str | None = None, controller_config: dict | None = None,
                 robot_rate_limit: bool | None = None, robot_model: str = "panda") -> None:
        if task not in DEFAULT_EPISODE_STEPS:
            raise ValueError(f"unknown task {task!r}; expected reach or push")
        if action_space not in ACTION_SPACES:
            raise ValueError(f"unknown action space {action_space!r}; expected one of {', '.join(ACTION_SPACES)}")
        check_rates(policy_hz, control_hz)
        self.task, self.space_name = task, action_space
        self.policy_hz, self.control_hz = int(policy_hz), int(control_hz)
        self.max_episode_steps = int(max_episode_steps or DEFAULT_EPISODE_STEPS[task])
        self.success_radius = float(success_radius)
        self.render_mode = render_mode
        self.weights = reward_weights or (rewards.REACH_WEIGHTS if task == "reach" else rewards.PUSH_WEIGHTS)
        self.profile = resolve_profile(profile)
        self.robot_rate_limit = bool(safety if robot_rate_limit is None else robot_rate_limit)
        self.robot_model = robot_model
        self.core = BridgeCore(task, profile=self.profile, seed=0 if seed is None else int(seed),
                               torque_rate_limit=self.robot_rate_limit, robot_model=robot_model)
        self.sim = self.core.sim
        self.controller = make_controller(action_space, policy_dt=1.0 / policy_hz, safety=safety,
                                          **{**(controller_config or {}), "robot_model": robot_model})
        self.obs_spec = ObservationSpec(task, box_orientation=box_orientation, robot_model=robot_model)
        self.builder = ObservationBuilder(self.obs_spec)
        self._goal_site = self.sim.model.site("goal").id
        self.action_space = gym.spaces.Box(-1.0, 1.0, (self.controller.dim,), dtype=np.float32)
        self.observation_space = gym.spaces.Box(-OBSERVATION_BOUND, OBSERVATION_BOUND, (self.obs_spec.dim,),
                                                dtype=np.float32)
        self.loop = ControlLoop(self.core, self.controller, self.control_hz, self.policy_hz)
        self._seed = seed
        self._prev_action = np.zeros(self.controller.dim)
        if seed is not None:
            self.np_random, _ = gym.utils.seeding.np_random(int(seed))

    # --- gymnasium API -------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        options = options or {}
        episode_seed = episode_seed_of(options, self.np_random)
        self.core.reset(seed=episode_seed)
        if "goal" in options:
            if self.task != "reach":
                raise ValueError("a goal option is for reach; push episodes are chosen by episode_seed")
            goal = np.asarray(options["goal"], dtype=float).reshape(3)
            self.sim.episode.goal = goal.copy()
            self.sim.model.site_pos[self._goal_site] = goal
        q, qd = self.sim.q, self.sim.qd
        self.loop.reset()
        self._prev_action[:] = 0.0
        return self._observation(q, qd), {"episode_seed": int(episode_seed)}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        sim, ctrl = self.sim, self.controller
        a, _ = self.loop.step(action)
        q, qd = sim.q, sim.qd
        tcp = sim.tcp_position()
        if self.task == "reach":
            reward, terms = rewards.reach_reward(tcp, sim.goal, q, qd, a, self._prev_action, self.weights)
            distance = float(np.linalg.norm(tcp - sim.goal))
        else:
            box = sim.box_pose()[0]
            reward, terms = rewards.push_reward(tcp, box, sim.goal, q, qd, a, self._prev_action, self.weights,
                                                sim.episode.q0)
            distance = float(np.linalg.norm(box[:2] - sim.goal[:2]))
        self._prev_action[:] = a
        terminated = self.task == "push" and box_lost(box, sim.box_speed())
        # A physics fault (sim_bridge.physics_faults) ends the episode where it happened: truncated,
        # not terminated, since the blow-up says nothing about the value of the state it left.
        fault = sim.fault
        truncated = (self.loop.k >= self.max_episode_steps or fault is not None) and not terminated
        info: dict[str, Any] = {"distance": distance, "terms": terms}
        if self.task == "push":
            info["box_lost"] = terminated
        if fault is not None:
            info["physics_fault"] = fault.describe()
        if terminated or truncated:
            metrics = ctrl.episode_metrics()
            info.update(is_success=not terminated and fault is None and distance < self.success_radius,
                        ecv=metrics.ecv, nte=metrics.nte)
        return self._observation(q, qd), float(reward), terminated, truncated, info

    def render(self) -> np.ndarray | None:
        if self.render_mode == "rgb_array":
            return self.sim.render(128, 128)
        return None

    def close(self) -> None:
        self.sim.close()

    # --- helpers -------------------------------------------------------------------
    def _observation(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        sim = self.sim
        if self.task == "reach":
            return self.builder.build(q, qd, sim.goal)
        position, quaternion = sim.box_pose()
        return self.builder.build(q, qd, sim.goal, box_position=position,
                                  box_yaw_rad=box_yaw(quaternion) if self.obs_spec.box_orientation else None)


def episode_seed_of(options: dict[str, Any], np_random: np.random.Generator) -> int:
    """The simulator episode a reset runs: ``options["episode_seed"]``, else one drawn from the env's RNG."""
    episode_seed = options.get("episode_seed")
    return int(np_random.integers(0, 2**31 - 1) if episode_seed is None else episode_seed)


def box_lost(position: np.ndarray, speed: float) -> bool:
    """True when the box is off the table top, lifted or flung (see the module notes)."""
    xy = position[:2]
    return bool(np.any(xy < BOX_AREA_LOW) or np.any(xy > BOX_AREA_HIGH) or position[2] < 0.0
                or position[2] > BOX_MAX_HEIGHT or speed > BOX_MAX_SPEED or not np.all(np.isfinite(position)))


def register_envs() -> None:
    for env_id, task in (("PandaReach-v0", "reach"), ("PandaPush-v0", "push")):
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point="policy_node.envs:PandaEnv", kwargs={"task": task})


register_envs()
