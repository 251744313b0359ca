"""The lifting task through the deployment's controllers: what the graph runs, as a gymnasium environment.

:class:`DeployedLift` is the lifting graph's composition without DDS: the sim bridge's core
(:class:`sim_bridge.lift_sim.LiftBridgeCore`: torque-driven arms at 1 kHz, a robot side per arm with
its torque checks, rate limit and watchdog) and one 1 kHz JV controller per arm
(:class:`controller_node.loop.ControlLoop`, the controller node's core, with :data:`CONTROLLER_BASE`:
the safety layer on). One policy step hands each arm's action to its controller and runs 50 physics
steps, the controllers ticking on every joint state, as the graph does in lockstep.

:class:`DeployedLiftEnv` puts it behind :class:`clas.envs.MultiPandaLiftEnv`'s interface (same
spaces, keys, reward B.1, success and ``info``), so a CLAS policy can be trained on what it meets when
deployed instead of MuJoCo's velocity actuators. Its observation is what the agents compute from the
topics (:class:`clas.agent.ClasAgent`): each arm's q and qd of the step's last joint state, the TCP
pose of the joint state 1 ms before (MuJoCo's body poses after ``mj_step``, the environment's rule)
and the pot's pose as the bridge publishes it. The reset is the bridge's
(:func:`sim_bridge.lift_scene.reset_lift` with ``numpy.random.default_rng(seed)``), so an evaluation
seed is the graph's episode of that seed. An episode ends by the time limit, or as ``terminated``
with ``info["unstable"]`` (reward 0) at a step where MuJoCo diverged: the bridge then brakes every arm
until the next reset.

Cost: the controllers' safety layer and the robot sides run in Python at 1 kHz, an order of magnitude
more per step than the velocity-actuator environment (``test/benchmarks/bench_clas_env.py`` prints both;
the figures are in docs/clas.md).
"""
from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from clas.agent import TcpPose
from clas.envs import (AGENT_ACTION_DIM, CENTRAL_KEY, CONTROL_HZ, EPISODE_STEPS, agent_keys, checked_action,
                       lift_reward, lift_spaces)
from controller_node.config import ControllerConfig
from controller_node.loop import ControlLoop, LoopSettings
from sim_bridge.lift_scene import KV
from sim_bridge.lift_sim import LiftBridgeCore, lifted

PHYSICS_PER_STEP = 1000 // CONTROL_HZ
# The controller of the lifting graph: JV with the safety layer on (the deployment setting), the
# environments' velocity bound (clas.envs: 0.5 QD_MAX), and the training actuators' law: stiffness 0 and
# damping kv make the JV law tau = K (q_d - q) + D (qd_d - qd) the velocity actuator's kv (qd_d - qd). Chosen by
# measurement (docs/clas.md, "Decentralised execution through the graph"): with the safety layer on it kept
# more of the environment's return than the controller's default impedance (600/50 N m/rad, N m s/rad).
CONTROLLER_BASE: dict[str, Any] = {"safety": True, "velocity_scale": 0.5, "robot_model": "panda",
                                   "stiffness": [0.0] * 7, "damping": [float(k) for k in KV]}


def loop_settings(**overrides: Any) -> LoopSettings:
    """The per-arm controller's settings: :data:`CONTROLLER_BASE` with ``overrides`` (ControllerConfig fields)."""
    return LoopSettings(action_space="JV", policy_rate=float(CONTROL_HZ), control_rate=1000.0, mode="lockstep",
                        config=ControllerConfig(**{**CONTROLLER_BASE, **overrides}))


class DeployedLift:
    """The bridge core and one controller per arm, stepped one policy step at a time (module notes)."""

    def __init__(self, scene: str, seed: int, settings: LoopSettings) -> None:
        self.settings = settings
        self.core = LiftBridgeCore(scene, seed)
        self.n_arms = self.core.n_arms
        self.loops = [ControlLoop(settings) for _ in range(self.n_arms)]
        # The joint state 1 ms before the latest, per arm: what the agents compute o_i's TCP pose from.
        self.q_before = [self.core.sim.q(i) for i in range(self.n_arms)]
        self.faulted = False

    def reset(self, seed: int) -> None:
        self.core.reset(seed)
        self.loops = [ControlLoop(self.settings) for _ in range(self.n_arms)]
        self.q_before = [self.core.sim.q(i) for i in range(self.n_arms)]
        self.faulted = False

    def act(self, arm: int, action: np.ndarray) -> None:
        """Arm ``arm``'s JV action for the coming policy step (its controller takes it at its next tick)."""
        loop = self.loops[arm]
        error = loop.action("JV", action, loop.control_time)
        if error:
            raise ValueError(error)

    def advance(self) -> None:
        """One policy step: 50 physics steps of 1 ms, each controller ticking on its arm's joint state."""
        core = self.core
        for _ in range(PHYSICS_PER_STEP):
            wall = core.steps * 1e-3  # the controllers' joint-state watchdog runs on this clock
            for i, loop in enumerate(self.loops):
                q, qd, _ = core.joint_state(i)
                self.q_before[i] = q
                loop.joint_state([], q, qd, wall)
                effort = loop.tick(wall, loop.control_time).effort
                core.submit(i, effort if effort is not None else np.zeros(7))
            core.step()
        self.faulted = self.faulted or core.sim.unstable


class DeployedLiftEnv(gym.Env):
    """The lifting task stepped through the deployment's controllers; see the module notes."""

    metadata = {"render_modes": [], "render_fps": CONTROL_HZ}

    def __init__(self, scene: str = "dual-arm-lift", max_episode_steps: int = EPISODE_STEPS,
                 controller: dict[str, Any] | None = None) -> None:
        if max_episode_steps < 1:
            raise ValueError(f"max_episode_steps must be positive, got {max_episode_steps}")
        self.scene = scene
        self.max_episode_steps = int(max_episode_steps)
        self.lift = DeployedLift(scene, 0, loop_settings(**(controller or {})))
        self.n_arms = self.lift.n_arms
        self.keys = agent_keys(self.n_arms)
        self._tcp_pose = [TcpPose(scene, i) for i in range(self.n_arms)]  # the agents' own kinematics
        self.observation_space, self.action_space = lift_spaces(self.n_arms)
        self._steps = 0

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        super().reset(seed=seed)
        # The bridge's reset of that seed; without one, a seed drawn from the environment's generator.
        self.lift.reset(int(seed) if seed is not None else int(self.np_random.integers(2**31)))
        self._steps = 0
        return self._observation(), self._info()

    def step(self, action: np.ndarray) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        a = checked_action(action, self.action_space)
        for i, arm_action in enumerate(a.reshape(self.n_arms, AGENT_ACTION_DIM)):
            self.lift.act(i, arm_action)
        self.lift.advance()
        self._steps += 1
        sim = self.lift.core.sim
        unstable = self.lift.faulted
        reward = 0.0 if unstable else lift_reward(sim.pot_height(), sim.pot_cos_tilt())
        truncated = self._steps >= self.max_episode_steps
        return self._observation(), reward, unstable, truncated, self._info()

    def pot_height(self) -> float:
        return self.lift.core.sim.pot_height()

    def pot_cos_tilt(self) -> float:
        return self.lift.core.sim.pot_cos_tilt()

    def _observation(self) -> dict[str, np.ndarray]:
        sim = self.lift.core.sim
        obs = {}
        for i, key in enumerate(self.keys):
            position, quat = self._tcp_pose[i](self.lift.q_before[i])
            obs[key] = np.concatenate([sim.q(i), sim.qd(i), position, quat]).astype(np.float32)
        position, quat = sim.pot_pose()
        obs[CENTRAL_KEY] = np.concatenate([position, quat]).astype(np.float32)
        return obs

    def _info(self) -> dict[str, Any]:
        height, cos_tilt = self.pot_height(), self.pot_cos_tilt()
        unstable = self.lift.faulted
        return {"pot_height": height, "pot_cos_tilt": cos_tilt, "unstable": unstable,
                "is_success": bool(not unstable and lifted(height, cos_tilt))}

    # Fig. 8.6's disturbance is an evaluation of the velocity-actuator environment only.
    def set_disturbance(self, force_range: tuple[float, float] | None) -> None:
        if force_range is not None:
            raise ValueError("the disturbance test runs in clas.envs.MultiPandaLiftEnv, not through the controllers")
