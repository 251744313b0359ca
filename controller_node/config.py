"""Controller settings with their defaults and validation (shared by the node and training)."""
from __future__ import annotations

from dataclasses import dataclass, field, fields, replace
from typing import TYPE_CHECKING

import numpy as np

from panda_common.parameters import schema_for
from panda_common.robot_models import MODELS, RobotLimits, limits_for

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

# The controller node's parameter schema holds the defaults: libfranka's joint impedance example
# (examples/joint_impedance_control.cpp) for the gains, and for the Cartesian position space a box
# in front of the robot (world = base frame) holding every reach goal, the table region of the push
# task and the neutral TCP position (0.307, 0, 0.487).
_DEFAULTS = schema_for("controller").defaults()
DEFAULT_STIFFNESS = tuple(_DEFAULTS["stiffness"])  # N m / rad
DEFAULT_DAMPING = tuple(_DEFAULTS["damping"])  # N m s / rad
DEFAULT_WORKSPACE_LOW = tuple(_DEFAULTS["workspace_low"])  # m
DEFAULT_WORKSPACE_HIGH = tuple(_DEFAULTS["workspace_high"])  # m


def _vec(value: ArrayLike, n: int, name: str) -> np.ndarray:
    arr = np.array(value, dtype=float).reshape(-1)
    if arr.size == 1:
        arr = np.full(n, float(arr[0]))
    if arr.size != n:
        raise ValueError(f"{name} needs {n} values (or one for all), got {arr.size}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr.tolist()}")
    return arr


@dataclass(frozen=True)
class ControllerConfig:
    """Everything an action-space controller needs besides the space and the policy step.

    stiffness, damping: diagonal joint impedance gains (K: N m/rad, D: N m s/rad).
    velocity_scale: JV/CV joint velocity targets are bounded by velocity_scale * QD_MAX (0.5: the
       velocity limit tuned for transfer, see policy_node.envs; policies trained before it record 1.0).
    workspace_low/high: the CP target box (m, world frame).
    max_linear_speed: CV bound per axis and CP speed clip (m/s).
    max_linear_acceleration: default c of the CV delta spaces (m/s^2).
    cartesian_gain: proportional gain of CP, xd_d = k (x_d - x) (1/s).
    orientation_gain: gain of the orientation-hold term of the IK (1/s).
    nullspace_gain: pull of the null-space term towards Q_NEUTRAL (1/s).
    ik_damping: damping of the least-squares pseudo-inverse.
    c: delta-space constant (scalar or one per action dimension); None: the
       bound of the derivative of the controlled variable (see action_spaces).
    safety: the deployment safety layer on or off.
    lowpass_cutoff: cutoff of the target low-pass filter (Hz).
    torque_rate_limit: the 1000 N m/s torque-rate limit (part of the safety layer).
    rate_limiter: "ruckig" (online filter, default) or "libfranka" (limitRate; needs ticks <= 2 ms
       and nearly feasible targets, see controller_node.safety).
    rmp_*: the RMP space (controller_node.rmp_space, thesis chapter 7): action scale (rad per
       unit action of the reactive displacement d_q), gains of the goal attractor (1/s^2, 1/s),
       of the reactive RMP (1/s^2, 1/s), joint-limit damping (1/s), sigma (rad/s) and barrier
       (0 = the thesis's zero potential, see controller_node.rmpflow.JointLimitRMP),
       rmp_rate (Hz at which RMPflow is re-evaluated, its qdd held in between),
       rmp_baseline (the goal attractor on: residual learning; off: vanilla learning),
       rmp_goal (TCP goal, m; None: the TCP at reset until set_goal).
    robot_model: the arm whose limits, joint names and Pinocchio model the controller uses
       (``panda`` or ``fr3``; :attr:`limits`).
    """
    stiffness: np.ndarray = field(default_factory=lambda: np.array(DEFAULT_STIFFNESS))
    damping: np.ndarray = field(default_factory=lambda: np.array(DEFAULT_DAMPING))
    velocity_scale: float = _DEFAULTS["velocity_scale"]
    workspace_low: np.ndarray = field(default_factory=lambda: np.array(DEFAULT_WORKSPACE_LOW))
    workspace_high: np.ndarray = field(default_factory=lambda: np.array(DEFAULT_WORKSPACE_HIGH))
    max_linear_speed: float = _DEFAULTS["max_linear_speed"]
    max_linear_acceleration: float = _DEFAULTS["max_linear_acceleration"]
    cartesian_gain: float = _DEFAULTS["cartesian_gain"]
    orientation_gain: float = _DEFAULTS["orientation_gain"]
    nullspace_gain: float = _DEFAULTS["nullspace_gain"]
    ik_damping: float = _DEFAULTS["ik_damping"]
    c: np.ndarray | float | None = None
    safety: bool = _DEFAULTS["safety_layer"]
    lowpass_cutoff: float = _DEFAULTS["lowpass_cutoff"]
    torque_rate_limit: bool = _DEFAULTS["torque_rate_limit"]
    rate_limiter: str = _DEFAULTS["rate_limiter"]
    rmp_action_scale: float = _DEFAULTS["rmp_action_scale"]
    rmp_goal_gain: float = _DEFAULTS["rmp_goal_gain"]
    rmp_goal_damping: float = _DEFAULTS["rmp_goal_damping"]
    rmp_reactive_gain: float = _DEFAULTS["rmp_reactive_gain"]
    rmp_reactive_damping: float = _DEFAULTS["rmp_reactive_damping"]
    rmp_limit_damping: float = _DEFAULTS["rmp_limit_damping"]
    rmp_limit_sigma: float = _DEFAULTS["rmp_limit_sigma"]
    rmp_limit_barrier: float = _DEFAULTS["rmp_limit_barrier"]
    rmp_baseline: bool = _DEFAULTS["rmp_baseline"]
    rmp_rate: float = _DEFAULTS["rmp_rate"]
    rmp_goal: np.ndarray | None = None
    robot_model: str = _DEFAULTS["robot_model"]

    def __post_init__(self) -> None:
        if self.robot_model not in MODELS:
            raise ValueError(f"robot_model must be one of {', '.join(MODELS)}, got {self.robot_model!r}")
        n = self.limits.n_joints
        set_ = lambda name, value: object.__setattr__(self, name, value)  # noqa: E731
        for name in ("stiffness", "damping"):
            arr = _vec(getattr(self, name), n, name)
            if np.any(arr < 0):
                raise ValueError(f"{name} must be non-negative, got {arr.tolist()}")
            set_(name, arr)
        for name in ("workspace_low", "workspace_high"):
            set_(name, _vec(getattr(self, name), 3, name))
        if np.any(self.workspace_high <= self.workspace_low):
            raise ValueError(f"workspace_high {self.workspace_high.tolist()} must exceed "
                             f"workspace_low {self.workspace_low.tolist()} on every axis")
        if not 0.0 < self.velocity_scale <= 1.0:
            raise ValueError(f"velocity_scale must lie in (0, 1], got {self.velocity_scale}")
        for name in ("max_linear_speed", "max_linear_acceleration", "cartesian_gain",
                     "lowpass_cutoff"):
            value = float(getattr(self, name))
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be positive, got {value}")
            set_(name, value)
        for name in ("orientation_gain", "nullspace_gain", "ik_damping"):
            value = float(getattr(self, name))
            if not (np.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be non-negative, got {value}")
            set_(name, value)
        if self.c is not None:
            c = np.array(self.c, dtype=float).reshape(-1)
            if c.size == 0:
                c = None
            elif not np.all(np.isfinite(c)) or np.any(c <= 0):
                raise ValueError(f"c must be positive, got {c.tolist()}")
            set_("c", c)
        for name in ("rmp_action_scale", "rmp_goal_gain", "rmp_reactive_gain", "rmp_limit_sigma", "rmp_rate"):
            value = float(getattr(self, name))
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be positive, got {value}")
            set_(name, value)
        for name in ("rmp_goal_damping", "rmp_reactive_damping", "rmp_limit_damping", "rmp_limit_barrier"):
            value = float(getattr(self, name))
            if not (np.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be non-negative, got {value}")
            set_(name, value)
        set_("rmp_baseline", bool(self.rmp_baseline))
        if self.rmp_goal is not None:
            set_("rmp_goal", _vec(self.rmp_goal, 3, "rmp_goal"))
        set_("safety", bool(self.safety))
        if self.rate_limiter not in ("ruckig", "libfranka"):
            raise ValueError(f"rate_limiter must be 'ruckig' or 'libfranka', got {self.rate_limiter!r}")

    @property
    def limits(self) -> RobotLimits:
        """The joint-space limits of :attr:`robot_model` (the Panda's: panda_common.panda_limits' arrays)."""
        return limits_for(self.robot_model)

    @property
    def joint_velocity_limit(self) -> np.ndarray:
        return self.velocity_scale * self.limits.qd_max

    def with_(self, **changes) -> ControllerConfig:
        return replace(self, **changes)


CONFIG_FIELDS = tuple(f.name for f in fields(ControllerConfig))
