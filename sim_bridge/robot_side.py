"""What the real Panda's controller box does with torque commands, without ROS.

The sim bridge node feeds every received command through :class:`RobotSide`
and steps the simulation with what it returns, as libfranka / the Franka
control box would:

- a command that is not 7 finite numbers is rejected (never applied) and
  counted; the last valid command stays in force;
- valid commands are clamped to ``TAU_MAX`` and rate-limited to
  ``TAU_RATE_MAX`` (1000 N m/s, i.e. 1 N m per 1 ms step); ``torque_rate_limit=False``
  drops the rate limit (training without the safety layer, see
  :mod:`policy_node.envs`);
- if no valid command arrived for ``watchdog_period`` seconds of robot time
  (the simulation clock) the arm is braked by joint damping, ``-D qd``, and
  one watchdog trip is counted; the first valid command releases the brake.
  Before the first command of an episode the arm is held the same way,
  without counting a trip (a real Panda's brakes are engaged until control
  starts).
- joint-limit hits (a joint within ``LIMIT_MARGIN`` of a limit) are reported
  once per approach.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from panda_common.arrays import clip

from panda_common.robot_models import RobotLimits, limits_for

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

DEFAULT_WATCHDOG_PERIOD = 0.020  # s
# Braking damping (N m s/rad): stops the arm from 1 rad/s within a few
# tens of ms without exceeding the torque limits at the Panda's joint speeds.
DEFAULT_BRAKE_DAMPING = (40.0, 40.0, 40.0, 40.0, 5.0, 5.0, 3.0)
LIMIT_MARGIN = 1e-3  # rad


@dataclass
class Event:
    """Something the robot reports: watchdog_brake, watchdog_release, joint_limit, rejected_command
    (and, from :class:`sim_bridge.bridge_core.BridgeCore`, obstacle_collision and sim_unstable)."""
    event: str
    detail: str


class RobotSide:
    """Validation, clamping, rate limiting, watchdog braking and joint-limit reports."""

    def __init__(self, watchdog_period: float = DEFAULT_WATCHDOG_PERIOD,
                 brake_damping: tuple[float, ...] | np.ndarray = DEFAULT_BRAKE_DAMPING,
                 dt: float = 0.001, torque_rate_limit: bool = True, limits: RobotLimits | None = None) -> None:
        self.limits = limits or limits_for("panda")
        if not watchdog_period > 0.0:
            raise ValueError(f"watchdog_period must be > 0 s, got {watchdog_period}")
        damping = np.asarray(brake_damping, dtype=float)
        if damping.shape != (self.limits.n_joints,) or not np.all(damping >= 0.0):
            raise ValueError(f"brake_damping must be {self.limits.n_joints} values >= 0, got {brake_damping}")
        self.watchdog_period = float(watchdog_period)
        self.brake_damping = damping
        self.max_step = self.limits.tau_rate_max * dt if torque_rate_limit else np.inf
        self._limit_low = self.limits.q_min + LIMIT_MARGIN
        self._limit_high = self.limits.q_max - LIMIT_MARGIN
        self.commands_applied = 0
        self.commands_rejected = 0
        self.watchdog_trips = 0
        self.joint_limit_hits = 0
        self.reset()

    def reset(self) -> None:
        """A new episode: hold until the first command; nothing carried over."""
        self._command: np.ndarray | None = None
        self._target = np.zeros(self.limits.n_joints)  # the command, clamped to TAU_MAX
        self._settled = False  # the output has reached the target: nothing to rate-limit until the next command
        self._last_valid_time = -math.inf
        self._output = np.zeros(self.limits.n_joints)
        self._at_limit = np.zeros(self.limits.n_joints, dtype=bool)
        self._any_at_limit = False
        self.braking = True
        self._tripped = False
        self.latched = False

    def latch_brake(self) -> None:
        """Brake until the next :meth:`reset`, whatever commands arrive (after a physics fault:
        the episode is over and motion restarts only from a new episode)."""
        self.latched = True
        self.braking = True

    def submit(self, effort: ArrayLike, time: float) -> str | None:
        """Take one command received at robot time ``time``; None if accepted, else why not."""
        try:
            tau = np.asarray(effort, dtype=float).reshape(-1)
        except (TypeError, ValueError) as exc:
            self.commands_rejected += 1
            return f"not numeric ({exc})"
        if tau.shape != (self.limits.n_joints,):
            self.commands_rejected += 1
            return f"expected {self.limits.n_joints} joint torques, got {tau.size}"
        if not np.isfinite(tau).all():
            self.commands_rejected += 1
            bad = [self.limits.joint_names[i] for i in np.flatnonzero(~np.isfinite(tau))]
            return f"non-finite torque (NaN/Inf) for {', '.join(bad)}"
        self._command = tau
        self._target = clip(tau, -self.limits.tau_max, self.limits.tau_max)
        self._settled = False
        self._last_valid_time = time
        self.commands_applied += 1
        return None

    def torque(self, time: float, qd: np.ndarray) -> tuple[np.ndarray, list[Event]]:
        """The gravity-free torque for the step starting at ``time``, and what to report."""
        events: list[Event] = []
        stale = self.latched or self._command is None or time - self._last_valid_time > self.watchdog_period
        if stale and not self.braking:
            self.braking = True
            self._tripped = True
            self.watchdog_trips += 1
            events.append(Event("watchdog_brake", f"no valid command for more than "
                                f"{self.watchdog_period * 1e3:.0f} ms: braking by joint damping"))
        elif not stale and self.braking:
            self.braking = False
            if self._tripped:
                events.append(Event("watchdog_release", "commands are back: braking released"))
            self._tripped = False
        if self.braking:
            # Braking is not rate limited: the real robot's brakes engage at once.
            target = -self.brake_damping * np.asarray(qd, dtype=float)
            self._output = clip(target, -self.limits.tau_max, self.limits.tau_max)
            self._settled = False
        elif not self._settled:
            # Training runs this every 1 ms step: skip the arithmetic once the target is reached.
            diff = self._target - self._output
            if np.abs(diff).max() <= self.max_step:
                self._output = self._target.copy()
                self._settled = True
            else:
                np.minimum(diff, self.max_step, out=diff)
                self._output = self._output + np.maximum(diff, -self.max_step, out=diff)
        return self._output.copy(), events

    def check_joint_limits(self, q: np.ndarray) -> list[Event]:
        """Report each joint that reaches a limit (once, until it leaves the margin again)."""
        at_limit = (q <= self._limit_low) | (q >= self._limit_high)
        if not self._any_at_limit and not at_limit.any():
            return []
        new = at_limit & ~self._at_limit
        self._at_limit = at_limit
        self._any_at_limit = bool(at_limit.any())
        events = []
        for i in np.flatnonzero(new):
            self.joint_limit_hits += 1
            side = "lower" if q[i] <= self.limits.q_min[i] + LIMIT_MARGIN else "upper"
            events.append(Event("joint_limit", f"{self.limits.joint_names[i]} at its {side} limit "
                                f"({q[i]:+.4f} rad)"))
        return events
