"""The multi-arm lifting scene as the sim bridge runs it, without ROS: N torque-driven Pandas and a welded pot.

The scene is :mod:`sim_bridge.lift_scene`'s, the one the CLAS training environments step
(:class:`clas.envs.MultiPandaLiftEnv`), built with ``actuation="torque"``: no actuators. Each arm
takes gravity-free joint torques from its own :class:`~sim_bridge.robot_side.RobotSide` (checks,
clamping to TAU_MAX, the 1000 N m/s rate limit, watchdog braking, joint-limit reports), exactly as the
single-arm bridge's Panda, stepped at 1 kHz (MuJoCo's step 1 ms, the 2 ms of the scene files halved as
the training run's ``--physics-dt 0.001``). Gravity: the links are gravity-compensated by MuJoCo's
``gravcomp`` as in training (the single-arm bridge compensates with the nominal Pinocchio model; here
the compensation is exact and the pot's weight is what the controllers carry). The reset is
:func:`sim_bridge.lift_scene.reset_lift` with ``numpy.random.default_rng(seed)``, the generator
gymnasium seeds an environment's ``reset(seed=...)`` with: the same seed gives the environment's
initial state (``test/test_lift_bridge.py``).

:class:`LiftBridgeCore` is what the ``lift_bridge`` node wraps: one robot side per arm and the
lockstep rule "a physics step runs once every arm's command for it has arrived" (:meth:`submit`
reports when that is so).
"""
from __future__ import annotations

import math
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from panda_common.robot_models import limits_for
from sim_bridge.lift_scene import SCENES, TABLE_TOP_Z, LiftLayout, canonical_quat, compile_lift, reset_lift
from sim_bridge.robot_side import DEFAULT_BRAKE_DAMPING, DEFAULT_WATCHDOG_PERIOD, Event, RobotSide

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

PHYSICS_DT = 0.001  # s
# Success of a lifting episode (clas.envs, the graph's runner): the pot above LIFT_HEIGHT and within MAX_TILT of
# level, where reward B.1 reaches its per-step maximum of 1.
LIFT_HEIGHT = 0.35  # m
MAX_TILT = math.radians(10.0)


def lifted(height: float, cos_tilt: float) -> bool:
    """The pot ``height`` m above the table and tilted by acos(``cos_tilt``) counts as lifted."""
    return height > LIFT_HEIGHT and cos_tilt >= math.cos(MAX_TILT)


class LiftSim:
    """A lifting scene stepped 1 ms at a time by per-arm joint torques (see the module notes)."""

    def __init__(self, scene: str = "dual-arm-lift", seed: int = 0) -> None:
        if scene not in SCENES:
            raise ValueError(f"unknown scene {scene!r}; expected one of {tuple(SCENES)}")
        self.scene = scene
        self.n_arms = SCENES[scene][1]
        self.limits = limits_for("panda")
        self.model = compile_lift(scene, actuation="torque")
        self.model.opt.timestep = PHYSICS_DT
        self.data = mujoco.MjData(self.model)
        self.layout = LiftLayout(self.model, self.n_arms)
        self.seed = int(seed)
        self.unstable = False  # MuJoCo reported a diverged step this episode
        self.reset(seed)

    def reset(self, seed: int) -> None:
        if not (isinstance(seed, (int, np.integer)) and seed >= 0):
            raise ValueError(f"seed must be an integer >= 0, got {seed!r}")
        self.seed = int(seed)
        reset_lift(self.model, self.data, self.layout, np.random.default_rng(self.seed))
        self.unstable = False

    def step(self, torques: np.ndarray) -> None:
        """1 ms with ``torques`` (n_arms, 7), gravity-free joint torques (N m), already clamped by the robot sides."""
        tau = np.asarray(torques, dtype=float)
        if tau.shape != (self.n_arms, self.limits.n_joints):
            raise ValueError(f"torques must have shape ({self.n_arms}, {self.limits.n_joints}), got {tau.shape}")
        d = self.data
        d.qfrc_applied[self.layout.dof.reshape(-1)] = tau.reshape(-1)
        before = d.warning[mujoco.mjtWarning.mjWARN_BADQACC].number
        mujoco.mj_step(self.model, d)
        if d.warning[mujoco.mjtWarning.mjWARN_BADQACC].number > before:
            self.unstable = True

    # -- what each arm reports ------------------------------------------------------------------------
    @property
    def time(self) -> float:
        return float(self.data.time)

    def q(self, arm: int) -> np.ndarray:
        return self.data.qpos[self.layout.qpos[arm]].copy()

    def qd(self, arm: int) -> np.ndarray:
        return self.data.qvel[self.layout.dof[arm]].copy()

    def tau_measured(self, arm: int) -> np.ndarray:
        """The applied gravity-free torque (gravcomp is MuJoCo's passive force, not in it)."""
        return self.data.qfrc_applied[self.layout.dof[arm]].copy()

    # -- the scene (o_c and ground truth) ---------------------------------------------------------------
    def pot_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Pot position (m, world) and quaternion (w x y z, w >= 0), as the environments' o_c."""
        body = self.layout.pot
        return self.data.xpos[body].copy(), canonical_quat(self.data.xquat[body].copy())

    def tcp_pose(self, arm: int) -> tuple[np.ndarray, np.ndarray]:
        """Ground truth: arm ``arm``'s TCP position (m, world) and quaternion (w x y z, w >= 0)."""
        body = self.layout.tcp[arm]
        return self.data.xpos[body].copy(), canonical_quat(self.data.xquat[body].copy())

    def pot_height(self) -> float:
        return float(self.data.xpos[self.layout.pot][2] - TABLE_TOP_Z)

    def pot_cos_tilt(self) -> float:
        return float(self.data.xmat[self.layout.pot][8])


class LiftBridgeCore:
    """The lifting scene behind one robot side per arm, with lockstep's all-commands rule."""

    def __init__(self, scene: str = "dual-arm-lift", seed: int = 0,
                 watchdog_period: float = DEFAULT_WATCHDOG_PERIOD,
                 brake_damping: tuple[float, ...] = DEFAULT_BRAKE_DAMPING, torque_rate_limit: bool = True) -> None:
        self.sim = LiftSim(scene, seed)
        self.n_arms = self.sim.n_arms
        self.robots = [RobotSide(watchdog_period, brake_damping, PHYSICS_DT, torque_rate_limit,
                                 limits=self.sim.limits) for _ in range(self.n_arms)]
        self.steps = 0
        self.physics_faults = 0
        self._fresh = np.zeros(self.n_arms, dtype=bool)

    def submit(self, arm: int, effort: ArrayLike) -> str | None:
        """Arm ``arm``'s command for the coming step; None if accepted, else why it was rejected.

        A rejected command counts as that arm's answer for the step (its last valid command is held, as
        1 ms passes on a real robot): lockstep waits for an answer from every arm, not for a good one."""
        if not 0 <= arm < self.n_arms:
            raise ValueError(f"arm must be in [0, {self.n_arms}), got {arm}")
        self._fresh[arm] = True
        return self.robots[arm].submit(effort, self.sim.time)

    def answered(self, arm: int) -> bool:
        """Arm ``arm`` has answered the current state."""
        return bool(self._fresh[arm])

    @property
    def all_submitted(self) -> bool:
        """Every arm has answered the current state: lockstep may step."""
        return bool(self._fresh.all())

    def step(self) -> list[tuple[int, Event]]:
        """One 1 ms physics step with what each robot side makes of its arm's latest command."""
        self._fresh[:] = False
        events: list[tuple[int, Event]] = []
        torques = np.empty((self.n_arms, self.sim.limits.n_joints))
        for i, robot in enumerate(self.robots):
            tau, arm_events = robot.torque(self.sim.time, self.sim.qd(i))
            torques[i] = tau
            events += [(i, e) for e in arm_events]
        was_unstable = self.sim.unstable
        self.sim.step(torques)
        self.steps += 1
        if self.sim.unstable and not was_unstable:
            self.physics_faults += 1
            for robot in self.robots:
                robot.latch_brake()
            events += [(i, Event("sim_unstable", "MuJoCo reported a diverged step (bad qacc): every arm braked "
                                 "until the next reset")) for i in range(self.n_arms)]
        for i, robot in enumerate(self.robots):
            events += [(i, e) for e in robot.check_joint_limits(self.sim.q(i))]
        return events

    def reset(self, seed: int) -> None:
        self.sim.reset(seed)
        for robot in self.robots:
            robot.reset()
        self._fresh[:] = False

    def joint_state(self, arm: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self.sim.q(arm), self.sim.qd(arm), self.sim.tau_measured(arm)
