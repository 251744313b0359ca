"""The 13 action spaces of thesis chapter 6, one ROS-free implementation for training and robot.

Usage (one controller per episode; any control rate: 120 Hz in training, 1 kHz on the robot)::

    from controller_node.spaces import ACTION_SPACES, make_controller
    ctrl = make_controller("JV", policy_dt=1 / 60)  # safety=False, gains=None, c=None, **config
    ctrl.reset(q, qd)                  # episode start: targets = current state
    ctrl.set_action(a, q, qd)          # once per policy step, a in [-1, 1]^ctrl.dim
    tau = ctrl.torque(q, qd, dt)       # every control tick (gravity-free, N m)
    ctrl.targets                       # (q_d, qd_d) of the last tick, after the safety layer
    ctrl.step_metrics()                # ECV flags of the latest step, NTE of the latest completed one
    ctrl.episode_metrics()             # their means since reset (Eqs. 6.5, 6.6)

GRAVITY: the returned torques never contain g(q). The real Panda compensates
its own gravity and libfranka expects gravity-free commands; the simulated
robot (``sim_bridge.simulation.PandaSim.step``) does the same. The ``+ g(q)``
of the impedance law therefore lives on the robot side.

Every action is normalised to [-1, 1]^dim (values outside are clipped).
The controlled variable v, its bounds [v_min, v_max] and the default c:

=========  ===  ==========================================  =====================  ===============
space      dim  controlled variable v                       bounds                 default c
=========  ===  ==========================================  =====================  ===============
JT         7    joint torque (N m)                          +-TAU_MAX              --
JP         7    joint position target q_d (rad)             [Q_MIN, Q_MAX]         --
JV         7    joint velocity target qd_d (rad/s)          +-s QD_MAX             --
CP         3    TCP position target x_d (m)                 workspace box          --
CV         3    TCP linear velocity target xd_d (m/s)       +-max_linear_speed     --
OI_JP      7    q_d <- clip(q + c a dt)                     [Q_MIN, Q_MAX]         QD_MAX (rad/s)
MI_JP      7    q_d <- clip(q_d + c a dt)                   [Q_MIN, Q_MAX]         QD_MAX (rad/s)
OI_JV      7    qd_d <- clip(qd + c a dt)                   +-s QD_MAX             QDD_MAX (rad/s^2)
MI_JV      7    qd_d <- clip(qd_d + c a dt)                 +-s QD_MAX             QDD_MAX (rad/s^2)
OI_CP      3    x_d <- clip(x + c a dt)                     workspace box          max_linear_speed
MI_CP      3    x_d <- clip(x_d + c a dt)                   workspace box          max_linear_speed
OI_CV      3    xd_d <- clip(xd + c a dt)                   +-max_linear_speed     max_linear_acceleration
MI_CV      3    xd_d <- clip(xd_d + c a dt)                 +-max_linear_speed     max_linear_acceleration
=========  ===  ==========================================  =====================  ===============

(s = ``velocity_scale``, dt = the policy step; defaults in :mod:`controller_node.config`:
workspace x 0.20..0.80, y -0.45..0.45, z 0.02..0.70 m; max_linear_speed 0.5 m/s;
max_linear_acceleration 5 m/s^2.) Non-delta spaces scale, ``v_d = v_min + (a + 1) / 2
(v_max - v_min)``, except JP, piecewise linearly around Q_NEUTRAL (a = 0: Q_NEUTRAL, a = +-1:
the limits); delta spaces add ``c a dt`` to the feedback (OI) or to the previous
target (MI) and clip. A default c equal to the bound of v's derivative makes a delta
space approximate the space one derivative higher (thesis section 6.1.3).

Every space but JT ends in the joint impedance law tau = K (q_d - q) + D (qd_d - qd):

* JP: q_d = v_d; qd_d = (q_d - q_d,prev) / dt over the policy step (first-order differentiation),
  clipped to +-QD_MAX (abs JP only; the delta JP spaces keep the plain difference).
* JV: qd_d = v_d; q_d integrates qd_d at every control tick from the previous target.
* CV: every tick qd_d = IK(xd_d, q) (:mod:`controller_node.cartesian`: 6-D Jacobian with the
  orientation of the episode start held, null-space pull to Q_NEUTRAL), then as JV.
* CP: every tick xd_d = cartesian_gain (x_d - x), clipped to max_linear_speed, then as CV.

q_d is clipped to [Q_MIN, Q_MAX]. Torques are always saturated at TAU_MAX (the motors can do no
more). With ``safety=True`` (deployment) every tick also passes the targets through a first-order
low-pass (5 Hz) and a rate limiter (velocity, acceleration, jerk): Ruckig as an online filter by
default, or libfranka's ``limitRate`` (``rate_limiter="libfranka"``, ticks of at most 2 ms); then
the torque through the 1000 N m/s rate limit. JT gets only the torque limits, as in the thesis.
Like libfranka, the layer filters what the space commands:

* position spaces (JP family, RMP): q_d is low-passed and the limiter tracks it (its position
  and velocity become q_d and qd_d);
* velocity spaces (JV, CV, CP families: q_d integrates qd_d): qd_d is low-passed, the limiter
  follows it (slowed as the measured joints approach their limits) and integrates it within the
  limits, and q_d restarts from the limiter's position every tick. Filtering the integrated q_d instead winds
  it up: whatever the limits hold back piles up ahead of the arm and is paid out after the policy
  has reversed (the shipped push JV policy, ROS-free at 1 kHz: 0 % success with that layer, 57 %
  with this one).
* holding (no fresh action): the limiter alone brakes onto the held position.

Metrics (:mod:`controller_node.metrics`): ECV from the joint velocity targets at each
:meth:`set_action` (for JT: from the measured joint velocity, the only motion it implies); NTE
of step t from v_d,t and the feedback v at step t+1 over v_max - v_min (NaN for JT, whose
torque is applied as commanded).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from panda_common.arrays import clip

from controller_node.cartesian import CartesianIK
from controller_node.config import ControllerConfig
from controller_node.metrics import EpisodeMetrics, MetricsRecorder, StepMetrics, normalized_tracking_error
from controller_node.safety import LowPassFilter, TorqueLimiter, approach_velocity, make_rate_limiter
from panda_common import panda_limits

BASE_SPACES = ("JT", "JP", "JV", "CP", "CV")
VELOCITY_BASES = ("JV", "CP", "CV")  # q_d integrates qd_d
JOINT_LIMIT_GAIN = 10.0  # 1/s: how the safety layer lets a velocity space approach a joint limit
ACTION_SPACES: tuple[str, ...] = BASE_SPACES + tuple(
    f"{mode}_{base}" for base in ("JP", "JV", "CP", "CV") for mode in ("OI", "MI"))

N = panda_limits.N_JOINTS


@dataclass(frozen=True)
class SpaceSpec:
    name: str
    base: str  # JT, JP, JV, CP, CV
    mode: str  # "abs", "OI" or "MI"
    dim: int
    low: np.ndarray  # bounds of the controlled variable
    high: np.ndarray
    c: np.ndarray | None  # delta constant per dimension
    centre: np.ndarray | None = None  # what a = 0 means in a non-delta space (None: the middle of the bounds)

    def scale(self, a: np.ndarray) -> np.ndarray:
        """A non-delta action in [-1, 1] to the controlled variable: centre at 0, the bounds at +-1."""
        if self.centre is None:
            return self.low + 0.5 * (a + 1.0) * (self.high - self.low)
        return self.centre + np.where(a >= 0.0, a * (self.high - self.centre), a * (self.centre - self.low))

    @property
    def cartesian(self) -> bool:
        return self.base in ("CP", "CV")


def space_spec(name: str, config: ControllerConfig | None = None) -> SpaceSpec:
    """Dimension, bounds and delta constant of one of the 13 spaces (every space:
    :func:`controller_node.spaces.space_spec`)."""
    config = config or ControllerConfig()
    if name not in ACTION_SPACES:
        raise ValueError(f"unknown action space {name!r}; expected one of {', '.join(ACTION_SPACES)}")
    mode, base = name.split("_") if "_" in name else ("abs", name)
    speed = np.full(3, config.max_linear_speed)
    limits = config.limits
    low, high, c_default = {
        "JT": (-limits.tau_max, limits.tau_max, None),
        "JP": (limits.q_min, limits.q_max, limits.qd_max),
        "JV": (-config.joint_velocity_limit, config.joint_velocity_limit, limits.qdd_max),
        "CP": (config.workspace_low, config.workspace_high, speed),
        "CV": (-speed, speed, np.full(3, config.max_linear_acceleration)),
    }[base]
    dim = len(low)
    c = None
    if mode != "abs":
        c = np.array(c_default if config.c is None else config.c, dtype=float).reshape(-1)
        if c.size == 1:
            c = np.full(dim, c[0])
        if c.size != dim:
            raise ValueError(f"c for {name} needs 1 or {dim} values, got {c.size}")
    # JP: a = 0 is the neutral posture, not the middle of the joint ranges (an upright, stretched arm
    # 75 cm from the goals, where r_dist has no slope: 300 k PPO steps learned nothing from there).
    centre = np.array(limits.q_neutral, dtype=float) if (mode, base) == ("abs", "JP") else None
    return SpaceSpec(name, base, mode, dim, np.array(low, dtype=float), np.array(high, dtype=float), c, centre)


class ActionSpaceController:
    """One action space: actions at the policy rate in, gravity-free torques per tick out."""

    def __init__(self, name: str, policy_dt: float, config: ControllerConfig | None = None,
                 spec: SpaceSpec | None = None) -> None:
        if not (np.isfinite(policy_dt) and policy_dt > 0):
            raise ValueError(f"policy_dt must be positive, got {policy_dt}")
        self.config = config or ControllerConfig()
        self.limits = limits = self.config.limits
        # A subclass space (RMP) brings its own spec; the base class knows only the 13.
        self.spec = spec if spec is not None else space_spec(name, self.config)
        self.policy_dt = float(policy_dt)
        self.name, self.dim = self.spec.name, self.spec.dim
        self.ik = (CartesianIK(self.config.joint_velocity_limit, self.config.orientation_gain,
                               self.config.nullspace_gain, self.config.ik_damping, self.config.robot_model)
                   if self.spec.cartesian else None)
        self.metrics = MetricsRecorder(limits.qd_max, limits.qdd_max, limits.qddd_max)
        self.lowpass = LowPassFilter(self.config.lowpass_cutoff, np.zeros(N))
        self.rate_limiter = make_rate_limiter(self.config.rate_limiter, np.zeros(N), limits)
        self.torque_limiter = TorqueLimiter(rate_limit=self.config.safety and self.config.torque_rate_limit,
                                            max_torque=limits.tau_max, max_rate=limits.tau_rate_max)
        self.holding = False
        self.reset(limits.q_neutral, np.zeros(N))

    # --- episode -----------------------------------------------------------------
    def reset(self, q: np.ndarray, qd: np.ndarray) -> None:
        """Episode start: every target is the current state (zero velocity), metrics cleared."""
        q, qd = self._state(q, qd)
        self._set_hold_targets(q)
        self._resync_filters(q, qd)
        self.metrics.reset(qd if self.spec.base == "JT" else np.zeros(N))
        self._has_action = False
        self.holding = False

    def hold(self, q: np.ndarray, qd: np.ndarray, resync: bool = False) -> None:
        """Hold ``q`` with zero velocity until the next action (any space, JT included).

        ``resync`` also restarts the safety filters from the measured state, for
        when commands were interrupted (the robot braked on its own meanwhile).
        """
        q, qd = self._state(q, qd)
        self._set_hold_targets(q)
        if resync:
            self._resync_filters(q, qd)
        self.metrics.restart_sequence(np.zeros(N))
        self._has_action = False  # no NTE across a hold
        self.holding = True

    def _set_hold_targets(self, q: np.ndarray) -> None:
        self._q_d, self._qd_d = clip(q, self.limits.q_min, self.limits.q_max), np.zeros(N)
        base = self.spec.base
        if base == "JT":
            self._v_d = np.zeros(N)
        elif base == "JP":
            self._v_d = self._q_d.copy()
        elif not self.spec.cartesian:  # JV, and velocity-like subclass spaces
            self._v_d = np.zeros(N)
        else:
            self.ik.hold_orientation_of(q)
            self._v_d = (clip(self.ik.position(q), self.spec.low, self.spec.high)
                         if base == "CP" else np.zeros(3))
        self._q_cmd, self._qd_cmd = self._q_d.copy(), np.zeros(N)
        self._tau = np.zeros(N)

    @property
    def integrates_velocity(self) -> bool:
        """True for the spaces whose q_d integrates qd_d (JV, CV, CP families)."""
        return self.spec.base in VELOCITY_BASES

    def _resync_filters(self, q: np.ndarray, qd: np.ndarray) -> None:
        self.lowpass.reset(clip(qd, -self.limits.qd_max, self.limits.qd_max) if self.integrates_velocity else q)
        self.rate_limiter.reset(q, qd)
        self.torque_limiter.reset()

    # --- policy step -------------------------------------------------------------
    def set_action(self, action: np.ndarray, q: np.ndarray, qd: np.ndarray) -> None:
        """Take the policy's action at the start of a policy step (state measured now)."""
        a = np.asarray(action, dtype=float).reshape(-1)
        if a.size != self.dim:
            raise ValueError(f"{self.name} expects an action of dimension {self.dim}, got {a.size}")
        if not np.isfinite(a).all():
            raise ValueError(f"{self.name} action is not finite: {a.tolist()}")
        a = clip(a, -1.0, 1.0)
        q, qd = self._state(q, qd)
        spec, dt = self.spec, self.policy_dt
        feedback = self._feedback(q, qd)
        if self._has_action and spec.base != "JT":
            self.metrics.record_nte(normalized_tracking_error(self._v_d, feedback, spec.low, spec.high))
        if spec.mode == "abs":
            v_d = spec.scale(a)
        else:
            origin = feedback if spec.mode == "OI" else self._v_d
            v_d = clip(origin + spec.c * a * dt, spec.low, spec.high)
        self._v_d = v_d
        if spec.base == "JT":
            self.metrics.record_targets(qd, dt)
        else:
            self._set_target(v_d, q)
            self.metrics.record_targets(self._qd_d, dt)
        self._has_action = True
        self.holding = False

    def _set_target(self, v_d: np.ndarray, q: np.ndarray) -> None:
        """(q_d, qd_d) from the new target v_d of the controlled variable; a subclass space overrides it."""
        base, dt = self.spec.base, self.policy_dt
        if base == "JP":
            self._qd_d = (v_d - self._q_d) / dt
            if self.spec.mode == "abs":
                # Deviation (docs/deviations.md): the thesis differentiates q_d and says no more. A policy's
                # absolute targets jump by radians between steps, and the difference, fed forward for the
                # whole step, drove the arm at 10-40 rad/s (bench_jp_tracking) and JP learned to stand
                # off; the robot cannot follow faster than its velocity limit anyway. The delta spaces'
                # targets move by at most c dt (c = qd_max) from q or q_d, and their shipped policies learned
                # with the plain difference: left alone.
                self._qd_d = clip(self._qd_d, -self.limits.qd_max, self.limits.qd_max)
            self._q_d = v_d.copy()
        elif base == "JV":
            self._qd_d = v_d.copy()
        else:
            self._qd_d = self._cartesian_joint_velocity(q)

    def _feedback(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """The measured counterpart v of the controlled variable."""
        base = self.spec.base
        if base == "JP":
            return q
        if base == "JV":
            return qd
        if base == "CP":
            return self.ik.position(q)
        if base == "CV":
            return self.ik.linear_velocity(q, qd)
        return np.zeros(N)  # JT: torque is applied as commanded

    def _cartesian_joint_velocity(self, q: np.ndarray) -> np.ndarray:
        if self.spec.base == "CV":
            xd_d = self._v_d
        else:
            xd_d = self.config.cartesian_gain * (self._v_d - self.ik.position(q))
            speed = float(np.linalg.norm(xd_d))
            if speed > self.config.max_linear_speed:
                xd_d = xd_d * (self.config.max_linear_speed / speed)
        return self.ik.joint_velocity(q, xd_d)

    # --- control tick ------------------------------------------------------------
    def torque(self, q: np.ndarray, qd: np.ndarray, dt: float) -> np.ndarray:
        """Gravity-free joint torque (N m) for this tick of ``dt`` seconds."""
        q, qd = self._state(q, qd)
        if not (np.isfinite(dt) and dt > 0):
            raise ValueError(f"control dt must be positive, got {dt}")
        base = self.spec.base
        if base == "JT" and not self.holding:
            self._tau = self.torque_limiter(self._v_d, dt)
            self._q_cmd, self._qd_cmd = q.copy(), qd.copy()
            return self._tau.copy()
        if not self.holding and base != "JP":
            if self.spec.cartesian:
                self._qd_d = self._cartesian_joint_velocity(q)
            self._q_d = clip(self._q_d + self._qd_d * dt, self.limits.q_min, self.limits.q_max)
        return self._track(q, qd, dt)

    def _track(self, q: np.ndarray, qd: np.ndarray, dt: float) -> np.ndarray:
        """(q_d, qd_d) -> safety layer (if on) -> joint impedance law -> torque limits."""
        cfg = self.config
        if cfg.safety:
            if dt > self.rate_limiter.max_dt + 1e-12:
                raise ValueError(f"the {cfg.rate_limiter} rate limiter needs control ticks of at most "
                                 f"{self.rate_limiter.max_dt * 1e3:.1f} ms, got {dt * 1e3:.2f} ms")
            self._q_cmd, self._qd_cmd = self._safety_layer(dt, q)
        else:
            self._q_cmd, self._qd_cmd = self._q_d.copy(), self._qd_d.copy()
        tau = cfg.stiffness * (self._q_cmd - q) + cfg.damping * (self._qd_cmd - qd)
        self._tau = self.torque_limiter(tau, dt)
        return self._tau.copy()

    def _safety_layer(self, dt: float, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Low-pass and rate limiter on this tick's targets, ``q`` the measured joints (module docstring)."""
        limiter = self.rate_limiter
        if self.holding:
            q_cmd, qd_cmd = limiter(self._q_d, dt)  # the low-pass would only delay the stop
            self.lowpass.reset(qd_cmd if self.integrates_velocity else q_cmd)
            return q_cmd, qd_cmd
        if self.integrates_velocity:
            qd = self.lowpass(self._qd_d, dt)
            a = limiter.max_acceleration
            # Braked on the measured joint, not on the integrated command: under a load the stiffness does not
            # hold (a lifted pot with the kv law: up to 1.15 rad, clas.layer_trace), the command runs ahead of the arm, and
            # braking on it stopped joints that were a radian from their limits (docs/clas.md).
            qd = clip(qd, approach_velocity(self.limits.q_min - q, JOINT_LIMIT_GAIN, a),
                         approach_velocity(self.limits.q_max - q, JOINT_LIMIT_GAIN, a))
            q_cmd, qd_cmd = limiter(None, dt, qd)
            # The commanded position stays within the limits, as the FCI requires of q_c.
            q_cmd = clip(q_cmd, self.limits.q_min, self.limits.q_max)
            limiter.position = q_cmd.copy()
            self._q_d = q_cmd.copy()  # the integrator goes on from what was commanded: no windup
            return q_cmd, qd_cmd
        previous = self.lowpass.value
        smoothed = self.lowpass(self._q_d, dt)
        return limiter(smoothed, dt, (smoothed - previous) / dt)

    # --- introspection -----------------------------------------------------------
    @property
    def targets(self) -> tuple[np.ndarray, np.ndarray]:
        """(q_d, qd_d) the last tick commanded, after the safety layer (JT: the measured state)."""
        return self._q_cmd.copy(), self._qd_cmd.copy()

    @property
    def raw_targets(self) -> tuple[np.ndarray, np.ndarray]:
        """(q_d, qd_d) of the action space, before the safety layer."""
        return self._q_d.copy(), self._qd_d.copy()

    @property
    def control_target(self) -> np.ndarray:
        """v_d: the target of the controlled variable (see the table above)."""
        return self._v_d.copy()

    @property
    def last_torque(self) -> np.ndarray:
        return self._tau.copy()

    def step_metrics(self) -> StepMetrics:
        return self.metrics.last

    def episode_metrics(self) -> EpisodeMetrics:
        return self.metrics.episode()

    @staticmethod
    def _state(q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        q = np.asarray(q, dtype=float).reshape(-1)
        qd = np.asarray(qd, dtype=float).reshape(-1)
        if q.size != N or qd.size != N:
            raise ValueError(f"joint state needs {N} positions and velocities, got {q.size}, {qd.size}")
        if not (np.isfinite(q).all() and np.isfinite(qd).all()):
            raise ValueError("joint state is not finite")
        return q, qd
