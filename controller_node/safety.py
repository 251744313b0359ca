"""The deployment safety layer: low-pass filter, rate limiter, torque limiter.

On the real Panda, libfranka applies these to every 1 kHz command (first the
low-pass filter, then ``limitRate``); the thesis deploys with them and trains
without them, because a rate limiter breaks the Markov property. Their logic
follows libfranka 0.9 (``lowpass_filter.cpp``, ``rate_limiting.cpp``), with one
difference: libfranka differentiates the robot's last commanded positions,
this limiter keeps its own (position, velocity, acceleration) state.

libfranka's ``limitRate`` only repairs commands that are nearly feasible
already (it has no position-level braking: a far target makes it overshoot
and cycle around it). The action spaces' targets are not (a JP action jumps),
so the default rate limiter is :class:`RuckigRateLimiter`, Ruckig's velocity
interface used as an online filter: every tick it plans a time-optimal
jerk-limited change from its own state to a commanded velocity and takes one
step of it, so it never leaves the limits. A position command becomes that
velocity as its feed-forward velocity plus :func:`approach_velocity` of the
remaining error: a feasible moving target is tracked without lag, an
infeasible one is followed as fast as the limits allow and settled on without
overshoot. (Planning to reach the target *state* (position and velocity) every
tick, as this filter did first, is no tracker: for a target just ahead that
moves away, the time-optimal way to arrive at its velocity is to back up
first, so a ramp from rest drove the joint backwards.)
"""
from __future__ import annotations

import numpy as np

from ruckig import ControlInterface, InputParameter, OutputParameter, Result, Ruckig, Synchronization

from panda_common import panda_limits
from panda_common.arrays import clip
from panda_common.robot_models import RobotLimits, limits_for

RATE_LIMITERS = ("ruckig", "libfranka")
DEFAULT_POSITION_GAIN = 10.0  # 1/s: the rate limiter's approach of a position error (0.1 s time constant)


def approach_velocity(error: np.ndarray, gain: float, max_acceleration: np.ndarray) -> np.ndarray:
    """Velocity that closes a position ``error``: ``gain * error`` near, ``sqrt(A |error|)`` far.

    The square-root branch is the speed from which the error can still be braked
    at half the acceleration limit, so the approach does not overshoot.
    """
    e = np.asarray(error, dtype=float)
    magnitude = np.abs(e)
    return np.copysign(np.minimum(gain * magnitude, np.sqrt(max_acceleration * magnitude)), e)


def lowpass_gain(dt: float, cutoff_hz: float) -> float:
    """libfranka's first-order filter gain for one sample of ``dt`` seconds."""
    if cutoff_hz <= 0.0 or dt <= 0.0:
        raise ValueError(f"cutoff ({cutoff_hz} Hz) and sample time ({dt} s) must be positive")
    return dt / (dt + 1.0 / (2.0 * np.pi * cutoff_hz))


class LowPassFilter:
    """First-order low-pass ``y <- y + g (x - y)``, ``g = dt / (dt + 1 / (2 pi f_c))``.

    The gain is recomputed from each call's ``dt``, so one filter serves any
    control rate; its -3 dB point is ``cutoff_hz`` (to a few percent below
    about a tenth of the sample rate).
    """

    def __init__(self, cutoff_hz: float, initial: np.ndarray) -> None:
        lowpass_gain(1e-3, cutoff_hz)  # validates the cutoff
        self.cutoff_hz = float(cutoff_hz)
        self.value = np.array(initial, dtype=float)

    def reset(self, value: np.ndarray) -> None:
        self.value = np.array(value, dtype=float)

    def __call__(self, x: np.ndarray, dt: float) -> np.ndarray:
        g = lowpass_gain(dt, self.cutoff_hz)
        self.value = self.value + g * (np.asarray(x, dtype=float) - self.value)
        return self.value.copy()


def max_rate_limiter_dt(max_acceleration: np.ndarray = panda_limits.QDD_MAX,
                        max_jerk: np.ndarray = panda_limits.QDDD_MAX) -> float:
    """Longest sample time for which :class:`JointRateLimiter` provably keeps its limits.

    The acceleration bound ``(J / A) (v_max - v)`` keeps the velocity below
    its limit and the jerk below J only while ``(J / A) dt <= 1``; for the
    Panda J / A = 500 1/s, so up to 2 ms.
    """
    return float(np.min(np.asarray(max_acceleration) / np.asarray(max_jerk)))


class JointRateLimiter:
    """libfranka's ``limitRate`` for joint position commands, per joint.

    From the commanded position it derives the velocity, clips the jerk, then
    the acceleration to ``min(A, (J / A) (V - v))`` (so that the velocity can
    still be braked within the jerk limit), and integrates. The output
    position, velocity and acceleration never exceed V, A and J as long as
    the state starts within them and ``dt <= max_rate_limiter_dt()``.
    """

    def __init__(self, initial_position: np.ndarray,
                 max_velocity: np.ndarray = panda_limits.QD_MAX,
                 max_acceleration: np.ndarray = panda_limits.QDD_MAX,
                 max_jerk: np.ndarray = panda_limits.QDDD_MAX) -> None:
        self.max_velocity = np.array(max_velocity, dtype=float)
        self.max_acceleration = np.array(max_acceleration, dtype=float)
        self.max_jerk = np.array(max_jerk, dtype=float)
        if np.any(self.max_velocity <= 0) or np.any(self.max_acceleration <= 0) or np.any(self.max_jerk <= 0):
            raise ValueError("rate limits must be positive")
        self.max_dt = max_rate_limiter_dt(self.max_acceleration, self.max_jerk)
        self.reset(initial_position)

    def reset(self, position: np.ndarray, velocity: np.ndarray | None = None) -> None:
        self.position = np.array(position, dtype=float)
        v = np.zeros_like(self.position) if velocity is None else np.asarray(velocity, dtype=float)
        self.velocity = clip(v, -self.max_velocity, self.max_velocity)
        self.acceleration = np.zeros_like(self.position)

    def __call__(self, commanded_position: np.ndarray | None, dt: float,
                 commanded_velocity: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Limited position and velocity for the next sample.

        A position command is differentiated (``commanded_velocity`` unused), as
        libfranka does for joint positions; with ``commanded_position=None`` the
        velocity is the command, as libfranka does for joint velocities.
        """
        if not 0.0 < dt <= self.max_dt + 1e-12:
            raise ValueError(f"rate limiter sample time {dt} s outside (0, {self.max_dt}] s")
        v_max, a_max, j_max = self.max_velocity, self.max_acceleration, self.max_jerk
        if commanded_position is not None:
            commanded_velocity = (np.asarray(commanded_position, dtype=float) - self.position) / dt
        elif commanded_velocity is None:
            raise ValueError("the rate limiter needs a commanded position or velocity")
        commanded_velocity = np.asarray(commanded_velocity, dtype=float)
        jerk = ((commanded_velocity - self.velocity) / dt - self.acceleration) / dt
        acceleration = self.acceleration + clip(jerk, -j_max, j_max) * dt
        safe_max = np.minimum(j_max / a_max * (v_max - self.velocity), a_max)
        safe_min = np.maximum(j_max / a_max * (-v_max - self.velocity), -a_max)
        acceleration = clip(acceleration, safe_min, safe_max)
        self.velocity = self.velocity + acceleration * dt
        self.acceleration = acceleration
        self.position = self.position + self.velocity * dt
        return self.position.copy(), self.velocity.copy()


class RuckigRateLimiter:
    """Ruckig as an online filter on joint position or velocity commands, within V, A and J at any sample time.

    Each call plans, per joint, the time-optimal jerk-limited change from the
    filter's (velocity, acceleration) to the command velocity (see the module
    docstring; clipped to the velocity limit) and advances it by ``dt``.
    """

    def __init__(self, initial_position: np.ndarray,
                 max_velocity: np.ndarray = panda_limits.QD_MAX,
                 max_acceleration: np.ndarray = panda_limits.QDD_MAX,
                 max_jerk: np.ndarray = panda_limits.QDDD_MAX,
                 position_gain: float = DEFAULT_POSITION_GAIN) -> None:
        self.max_velocity = np.array(max_velocity, dtype=float)
        self.max_acceleration = np.array(max_acceleration, dtype=float)
        self.max_jerk = np.array(max_jerk, dtype=float)
        if np.any(self.max_velocity <= 0) or np.any(self.max_acceleration <= 0) or np.any(self.max_jerk <= 0):
            raise ValueError("rate limits must be positive")
        if not (np.isfinite(position_gain) and position_gain > 0):
            raise ValueError(f"position_gain must be positive, got {position_gain}")
        self.position_gain = float(position_gain)
        self.max_dt = float("inf")
        n = self.max_velocity.size
        self._input, self._output = InputParameter(n), OutputParameter(n)
        self._input.max_velocity = self.max_velocity.tolist()
        self._input.max_acceleration = self.max_acceleration.tolist()
        self._input.max_jerk = self.max_jerk.tolist()
        self._input.synchronization = Synchronization.No  # per joint, like limitRate
        self._input.control_interface = ControlInterface.Velocity
        self._input.target_acceleration = [0.0] * n
        self._otg: Ruckig | None = None
        self._otg_dt = 0.0
        self._fallback = JointRateLimiter(initial_position, max_velocity, max_acceleration, max_jerk)
        self.failures = 0
        self.reset(initial_position)

    def reset(self, position: np.ndarray, velocity: np.ndarray | None = None) -> None:
        self.position = np.array(position, dtype=float)
        v = np.zeros_like(self.position) if velocity is None else np.asarray(velocity, dtype=float)
        self.velocity = clip(v, -self.max_velocity, self.max_velocity)
        self.acceleration = np.zeros_like(self.position)

    def __call__(self, commanded_position: np.ndarray | None, dt: float,
                 commanded_velocity: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Limited position and velocity for the next sample.

        A position command is tracked with ``commanded_velocity`` (default 0) as
        its feed-forward velocity; with ``commanded_position=None`` the filter
        follows ``commanded_velocity`` alone.
        """
        if not dt > 0.0:
            raise ValueError(f"rate limiter sample time must be positive, got {dt}")
        if commanded_position is None and commanded_velocity is None:
            raise ValueError("the rate limiter needs a commanded position or velocity")
        if self._otg is None or dt != self._otg_dt:
            self._otg, self._otg_dt = Ruckig(self.max_velocity.size, dt), dt
        inp, out = self._input, self._output
        velocity = (np.zeros_like(self.position) if commanded_velocity is None
                    else np.asarray(commanded_velocity, dtype=float))
        if commanded_position is not None:
            velocity = velocity + approach_velocity(np.asarray(commanded_position, dtype=float) - self.position,
                                                    self.position_gain, self.max_acceleration)
        inp.current_position = self.position.tolist()
        inp.current_velocity = self.velocity.tolist()
        inp.current_acceleration = self.acceleration.tolist()
        inp.target_velocity = clip(velocity, -self.max_velocity, self.max_velocity).tolist()
        result = self._otg.update(inp, out)
        if result in (Result.Working, Result.Finished):
            self.position = np.array(out.new_position)
            self.velocity = np.array(out.new_velocity)
            self.acceleration = np.array(out.new_acceleration)
        else:  # never seen; libfranka's rule keeps the limits from the same state
            self.failures += 1
            fb = self._fallback
            fb.position, fb.velocity, fb.acceleration = self.position, self.velocity, self.acceleration
            self.position, self.velocity = fb(None, min(dt, fb.max_dt), clip(velocity, -self.max_velocity, self.max_velocity))
            self.acceleration = fb.acceleration.copy()
        return self.position.copy(), self.velocity.copy()


def make_rate_limiter(kind: str, initial_position: np.ndarray,
                      limits: RobotLimits | None = None) -> JointRateLimiter | RuckigRateLimiter:
    """A rate limiter within ``limits``' joint velocity, acceleration and jerk (default the Panda's)."""
    limits = limits or limits_for("panda")
    if kind == "ruckig":
        return RuckigRateLimiter(initial_position, limits.qd_max, limits.qdd_max, limits.qddd_max)
    if kind == "libfranka":
        return JointRateLimiter(initial_position, limits.qd_max, limits.qdd_max, limits.qddd_max)
    raise ValueError(f"unknown rate limiter {kind!r}; expected one of {RATE_LIMITERS}")


class TorqueLimiter:
    """Torque saturation at TAU_MAX and, optionally, libfranka's 1000 N m/s rate limit."""

    def __init__(self, rate_limit: bool = True,
                 max_torque: np.ndarray = panda_limits.TAU_MAX,
                 max_rate: float = panda_limits.TAU_RATE_MAX) -> None:
        self.rate_limit = bool(rate_limit)
        self.max_torque = np.array(max_torque, dtype=float)
        self.max_rate = float(max_rate)
        self.last = np.zeros_like(self.max_torque)

    def reset(self, tau: np.ndarray | None = None) -> None:
        self.last = np.zeros_like(self.max_torque) if tau is None else np.array(tau, dtype=float)

    def __call__(self, tau: np.ndarray, dt: float) -> np.ndarray:
        tau = np.asarray(tau, dtype=float)
        if self.rate_limit:
            step = self.max_rate * dt
            tau = clip(tau, self.last - step, self.last + step)
        tau = clip(tau, -self.max_torque, self.max_torque)
        self.last = tau.copy()
        return tau
