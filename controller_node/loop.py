"""The controller node's ROS-free core: settings, input checks, watchdogs and the tick.

The node only turns messages into calls of :class:`ControlLoop` and its
results back into messages.

Watchdogs: with no good action for ``action_timeout`` (0.1 s) the controller
holds the current position (zero-velocity target) until the next good one;
with no joint state for ``joint_state_timeout`` (20 ms) it publishes no torque
at all (the robot side brakes) and, once states return, restarts its safety
filters from the measured state and holds there. A rejected action (wrong
space, dimension, NaN/Inf) changes nothing: the last good target stays.
In ``lockstep`` mode action ages are counted in control ticks (simulated time)
and the joint-state watchdog in wall time.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from controller_node.action_spaces import ActionSpaceController
from controller_node.spaces import CONTROLLER_SPACES, RMP_SPACE, make_controller
from controller_node.config import ControllerConfig
from controller_node.metrics import StepMetrics
from panda_common import panda_limits

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

MODES = ("lockstep", "realtime")


@dataclass(frozen=True)
class LoopSettings:
    action_space: str = "JV"
    policy_rate: float = 60.0  # Hz: the policy step dt = 1 / policy_rate
    control_rate: float = 1000.0  # Hz
    mode: str = "lockstep"
    action_timeout: float = 0.1  # s
    joint_state_timeout: float = 0.02  # s
    config: ControllerConfig = field(default_factory=ControllerConfig)

    def __post_init__(self) -> None:
        if self.action_space not in CONTROLLER_SPACES:
            raise ValueError(f"action_space {self.action_space!r} is not one of {', '.join(CONTROLLER_SPACES)}")
        if self.mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {self.mode!r}")
        for name in ("policy_rate", "control_rate", "action_timeout", "joint_state_timeout"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive number, got {value!r}")
        if self.policy_rate > self.control_rate:
            raise ValueError(f"policy_rate {self.policy_rate} Hz exceeds control_rate {self.control_rate} Hz")

    @property
    def control_dt(self) -> float:
        return 1.0 / self.control_rate


@dataclass
class TickResult:
    """What one tick produced; ``effort`` is None when no torque may be sent."""
    effort: np.ndarray | None
    q_desired: np.ndarray
    qd_desired: np.ndarray
    tracking_error: np.ndarray
    metrics: StepMetrics
    holding: bool
    joint_state_stale: bool
    rejected_actions: int


class ControlLoop:
    def __init__(self, settings: LoopSettings) -> None:
        self.settings = settings
        self.controller: ActionSpaceController = make_controller(
            settings.action_space, 1.0 / settings.policy_rate, config=settings.config,
            safety=settings.config.safety)
        self._joint_names = settings.config.limits.joint_names  # looked up once, not per 1 kHz state
        self.rejected_actions = 0
        self.rejected_goals = 0
        self.ticks = 0
        self._q: np.ndarray | None = None
        self._qd = np.zeros(panda_limits.N_JOINTS)
        self._state_time = -math.inf  # wall time of the last good joint state
        self._pending: np.ndarray | None = None
        self._action_time = -math.inf  # control time of the last good action
        self._started = False
        self._stale = True
        self._zero = np.zeros(panda_limits.N_JOINTS)
        self._goal: np.ndarray | None = None  # RMP: the attractor goal, applied at (and after) the first tick

    # --- inputs ------------------------------------------------------------------
    def joint_state(self, names: Sequence[str], position: np.ndarray, velocity: np.ndarray,
                    wall_time: float) -> str | None:
        """Take one /joint_states message; returns why it was rejected, or None."""
        position = np.asarray(position, dtype=float)
        velocity = np.asarray(velocity, dtype=float)
        names = list(names)
        if names:
            joint_names = self._joint_names
            try:
                order = [names.index(n) for n in joint_names]
            except ValueError:
                missing = [n for n in joint_names if n not in names]
                return f"joint state rejected: joints {missing} missing"
            if len(position) != len(names) or len(velocity) != len(names):
                return (f"joint state rejected: {len(names)} names but {len(position)} positions "
                        f"and {len(velocity)} velocities")
            position, velocity = position[order], velocity[order]
        elif len(position) != panda_limits.N_JOINTS or len(velocity) != panda_limits.N_JOINTS:
            return (f"joint state rejected: need {panda_limits.N_JOINTS} positions and velocities, "
                    f"got {len(position)} and {len(velocity)}")
        if not (np.isfinite(position).all() and np.isfinite(velocity).all()):
            return "joint state rejected: position or velocity not finite"
        self._q, self._qd, self._state_time = position, velocity, wall_time
        return None

    def action(self, action_space: str, data: ArrayLike, clock: float) -> str | None:
        """Take one policy action (``clock``: see :meth:`tick`); returns why it was rejected, or None."""
        expected = self.controller.name
        data = np.asarray(data, dtype=float).reshape(-1)
        reason = None
        if action_space != expected:
            reason = f"action rejected: space {action_space!r} but this controller runs {expected!r}"
        elif data.size != self.controller.dim:
            reason = f"action rejected: {expected} needs {self.controller.dim} values, got {data.size}"
        elif not np.isfinite(data).all():
            reason = f"action rejected: not finite ({data.tolist()})"
        if reason is not None:
            self.rejected_actions += 1
            return reason + "; holding the last good target"
        self._pending = data
        self._action_time = clock
        return None

    @property
    def needs_goal(self) -> bool:
        """The RMP space's goal attractor takes a TCP goal (:meth:`goal`)."""
        return self.controller.name == RMP_SPACE

    def goal(self, position: ArrayLike) -> str | None:
        """Take the RMP attractor's TCP goal (m, world frame); returns why it was rejected, or None."""
        if not self.needs_goal:
            return f"goal rejected: the {self.controller.name} space takes no goal"
        position = np.asarray(position, dtype=float).reshape(-1)
        if position.size != 3 or not np.isfinite(position).all():
            self.rejected_goals += 1
            return (f"goal rejected: need 3 finite coordinates, got {position.tolist()}; keeping the last goal "
                    f"[{self.rejected_goals} rejected so far]")
        self._goal = position
        if self._started:
            self.controller.set_goal(position)
        return None

    @property
    def control_time(self) -> float:
        """Ticks times the control period: the clock of the action watchdog in lockstep."""
        return self.ticks * self.settings.control_dt

    # --- the tick ----------------------------------------------------------------
    def joint_state_stale(self, wall_time: float) -> bool:
        return wall_time - self._state_time > self.settings.joint_state_timeout

    def tick(self, wall_time: float, clock: float) -> TickResult:
        """One control tick at ``wall_time`` (joint-state watchdog); ``clock`` times the action
        watchdog: wall time in realtime mode, :attr:`control_time` in lockstep."""
        ctrl = self.controller
        if self._q is None or self.joint_state_stale(wall_time):
            self._stale = True
            return self._result(None)
        q, qd = self._q, self._qd
        if not self._started:
            ctrl.reset(q, qd)
            if self._goal is not None:  # reset set the attractor to the TCP; a goal came first
                ctrl.set_goal(self._goal)
            ctrl.hold(q, qd)  # no action yet
            self._started = True
        elif self._stale:
            ctrl.hold(q, qd, resync=True)
        self._stale = False
        self.ticks += 1
        if self._pending is not None:
            ctrl.set_action(self._pending, q, qd)
            self._pending = None
        elif not ctrl.holding and clock - self._action_time > self.settings.action_timeout:
            ctrl.hold(q, qd)
        effort = ctrl.torque(q, qd, self.settings.control_dt)
        return self._result(effort)

    def _result(self, effort: np.ndarray | None) -> TickResult:
        ctrl = self.controller
        q_d, qd_d = ctrl.targets
        q = self._q if self._q is not None else q_d
        return TickResult(effort=effort, q_desired=q_d, qd_desired=qd_d, tracking_error=q_d - q,
                          metrics=ctrl.step_metrics(), holding=ctrl.holding,
                          joint_state_stale=self._stale, rejected_actions=self.rejected_actions)
