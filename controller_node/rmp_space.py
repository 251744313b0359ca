"""The RMP motion action space of thesis chapter 7 (``make_controller("RMP", ...)``).

Action: a in [-1, 1]^7, the reactive RMP's target displacement d_q = rmp_action_scale * a
(rad, default 0.5 rad per unit: bounds +-0.5 rad per joint). At each policy step the
reactive leaf's goal becomes q_g = q_r - d_q, with q_r the RMP state at that instant, so
the leaf starts the step at exactly d_q = q - q_g = the action (Eq. 7.4: f_r = -k d_q - w qd).
a = 0 leaves the baseline alone (the reactive RMP then only adds joint-space inertia and
damping); that is what residual learning (RPL) starts from.

At ``rmp_rate`` (120 Hz by default, the thesis's control rate; at most every tick, and
always at the first tick after an action), RMPflow (:mod:`controller_node.rmpflow`: reactive + goal attractor +
joint limits; without the goal attractor when ``rmp_baseline`` is False, vanilla learning)
gives qdd at the RMP state (q_r, qd_r); held in between, every control tick semi-implicit
Euler integrates it into
qd_r += qdd dt (clipped to +-velocity_scale QD_MAX) and q_r += qd_r dt (clipped to the joint
limits), and (q_d, qd_d) = (q_r, qd_r) are tracked by the joint impedance law, through the
safety layer when it is on. RMPflow runs on its own state, a reference generator started
from the measured state at reset (the thesis tracks "the motion trajectories given by the
RMP as desired trajectories"): fed the measured state instead, the second-order system would
integrate tracking error and encoder noise.

Goal: :meth:`RMPController.set_goal` (TCP, m, world frame) after each :meth:`reset`; until
then ``rmp_goal`` or, if that is None, the TCP position at reset (hold in place).

Metrics: ECV from qd_r at each action, as the joint spaces; NTE takes d_q as the controlled
variable (bounds +-rmp_action_scale) and q_{t+1} - q_g,t as its feedback.

Rates: the impedance law must run faster than 120 Hz on this arm. Where joints 1 and 3
align (q2 near 0, which the RMP baseline passes through on many reach paths) the
counter-rotating mode has little inertia, and libfranka's D = 50 N m s/rad with an 8 ms
zero-order hold oscillates (+-3 rad/s measured on ``nominal``). RMPflow therefore runs at
``rmp_rate`` while the tick (integration + impedance law) runs at the control rate: 1 kHz
on the robot and in the obstacle environment.
"""
from __future__ import annotations

import numpy as np

from panda_common.arrays import clip

from controller_node.action_spaces import ActionSpaceController, SpaceSpec
from controller_node.config import ControllerConfig
from controller_node.rmpflow import ObstacleAvoidanceRMPflow, RMPGains
from panda_common import panda_limits
from panda_common.panda_model import PandaKinematics


# Chapter 7's RMP motion space, kept apart from chapter 6's 13 (which the chapter-6 studies iterate over).
RMP_SPACE = "RMP"


def rmp_space_spec(config: ControllerConfig | None = None) -> SpaceSpec:
    """a = the reactive joint displacement d_q / rmp_action_scale."""
    config = config or ControllerConfig()
    scale = np.full(panda_limits.N_JOINTS, config.rmp_action_scale)
    return SpaceSpec(RMP_SPACE, RMP_SPACE, "abs", panda_limits.N_JOINTS, -scale, scale, None)


def rmp_gains(config: ControllerConfig) -> RMPGains:
    return RMPGains(goal_gain=config.rmp_goal_gain, goal_damping=config.rmp_goal_damping,
                    reactive_gain=config.rmp_reactive_gain, reactive_damping=config.rmp_reactive_damping,
                    limit_damping=config.rmp_limit_damping, limit_sigma=config.rmp_limit_sigma,
                    limit_barrier=config.rmp_limit_barrier)


class RMPController(ActionSpaceController):
    """The RMP space: policy actions set the reactive RMP; RMPflow's qdd becomes (q_d, qd_d)."""

    def __init__(self, policy_dt: float, config: ControllerConfig | None = None) -> None:
        config = config or ControllerConfig()
        if config.robot_model != "panda":
            raise ValueError(f"the RMP space runs on the Panda only (its RMPflow and joint-limit RMPs are the "
                             f"Panda's), not robot_model {config.robot_model!r}")
        self._kinematics = PandaKinematics()
        self.rmpflow = ObstacleAvoidanceRMPflow(np.zeros(3), rmp_gains(config), baseline=config.rmp_baseline)
        self._q_goal = np.array(panda_limits.Q_NEUTRAL, dtype=float)
        self._rmp_period = 1.0 / config.rmp_rate
        self._qdd = np.zeros(panda_limits.N_JOINTS)
        self._since_rmp: float | None = None
        super().__init__(RMP_SPACE, policy_dt, config, spec=rmp_space_spec(config))

    # --- goal and action -------------------------------------------------------------
    def reset(self, q: np.ndarray, qd: np.ndarray) -> None:
        super().reset(q, qd)
        q, _ = self._state(q, qd)
        goal = self.config.rmp_goal if self.config.rmp_goal is not None else self._kinematics.forward(q)[0]
        self.rmpflow.set_goal(goal)

    def set_goal(self, goal: np.ndarray) -> None:
        """TCP goal of the baseline attractor (m, world frame); raises ValueError if not 3 finite values."""
        self.rmpflow.set_goal(goal)

    @property
    def goal(self) -> np.ndarray:
        return self.rmpflow.goal

    @property
    def joint_goal(self) -> np.ndarray:
        """q_g of the reactive RMP (rad)."""
        return self._q_goal.copy()

    def _set_hold_targets(self, q: np.ndarray) -> None:
        super()._set_hold_targets(q)
        self._since_rmp = None  # re-evaluate at the next tick
        self._q_goal = self._q_d.copy()
        self.rmpflow.set_joint_target(self._q_goal)

    def _set_target(self, d_q: np.ndarray, q: np.ndarray) -> None:
        self._since_rmp = None  # a new action takes effect at the next tick
        self._q_goal = self._q_d - d_q
        self.rmpflow.set_joint_target(self._q_goal)

    def _feedback(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        return q - self._q_goal

    # --- control tick ----------------------------------------------------------------
    def torque(self, q: np.ndarray, qd: np.ndarray, dt: float) -> np.ndarray:
        q, qd = self._state(q, qd)
        if not (np.isfinite(dt) and dt > 0):
            raise ValueError(f"control dt must be positive, got {dt}")
        if not self.holding:
            self._integrate(dt)
        return self._track(q, qd, dt)

    def _integrate(self, dt: float) -> None:
        if self._since_rmp is None or self._since_rmp >= self._rmp_period - 1e-9:
            self._qdd = self.rmpflow.acceleration(self._q_d, self._qd_d)
            self._since_rmp = 0.0
        self._since_rmp += dt
        qdd = self._qdd
        limit = self.config.joint_velocity_limit
        qd_r = clip(self._qd_d + qdd * dt, -limit, limit)
        q_r = self._q_d + qd_r * dt
        low, high = q_r < panda_limits.Q_MIN, q_r > panda_limits.Q_MAX
        # At a limit the reference stops there instead of pushing into it.
        qd_r[(low & (qd_r < 0)) | (high & (qd_r > 0))] = 0.0
        self._q_d = clip(q_r, panda_limits.Q_MIN, panda_limits.Q_MAX)
        self._qd_d = qd_r

    @property
    def last_acceleration(self) -> np.ndarray:
        """RMPflow's latest qdd (rad/s^2)."""
        return self._qdd.copy()
