"""franka_bridge without ROS: libfranka's 1 kHz torque loop, through franky, behind sim_bridge's command contract.

:class:`FrankaCore` owns one ``franky.Robot``. Torque commands are gravity-free joint torques, as
libfranka expects (the control box adds g(q)); the core checks each one before libfranka sees it
(:func:`check_torque`: 7 finite values within the arm's torque limits; a bad one is rejected and
counted, never clamped, and the last valid command stays in force) and hands the valid ones to
franky's ``SimpleTorqueMotion``, whose loop runs in libfranka's C++ control thread while
:meth:`FrankaCore.submit` only publishes the newest torque to it.

The core's states (:class:`State`):

- ``armed``: connected, not in torque control. The first valid command starts the torque loop.
- ``torque``: the loop runs on the latest valid command, at the robot's rate.
- ``held``: no valid command came for ``watchdog_period`` s of robot time, and franky's signal
  watchdog (``SimpleTorqueMotion.signal_timeout``) ended the loop: libfranka no longer commands the
  arm, which the control box then holds at rest. Commands are refused until :meth:`reset` or
  :meth:`recover` re-arms the core.
- ``fault``: libfranka reported an error (a reflex of the robot, a lost connection, a rejected
  command, ...): reported once as a ``robot_error`` event, and commands and resets are refused until
  :meth:`recover` (libfranka's ``automaticErrorRecovery``) succeeds. Nothing recovers on its own.
- ``resetting``: the reset motion (a franky ``JointMotion`` to the start posture) runs.

Deviation from ``sim_bridge``: the simulated robot releases its watchdog brake on the next valid
command; a real arm whose controller went silent stays stopped until someone re-arms it.
"""
from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass, field
from enum import StrEnum
from typing import TYPE_CHECKING

import numpy as np

from panda_common.robot_models import RobotLimits

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

try:
    import franky
except ImportError as _error:  # a pinned requirement (requirements.txt): say so instead of a bare ImportError
    raise ImportError(f"franka_bridge needs franky-control (pinned in requirements.txt): {_error}") from _error

REALTIME_CONFIGS = {"enforce": franky.RealtimeConfig.Enforce, "ignore": franky.RealtimeConfig.Ignore}
CONTROL_PERIOD = 0.001  # s, libfranka's control cycle
LIMIT_MARGIN = 1e-3  # rad: a joint this close to a limit is reported at it (as sim_bridge does)


class State(StrEnum):
    ARMED = "armed"
    TORQUE = "torque"
    HELD = "held"
    FAULT = "fault"
    RESETTING = "resetting"


@dataclass
class Event:
    """Something to report on the events topic: watchdog_brake, robot_error, rejected_command,
    joint_limit, torque_start, torque_end, reset, recovered."""
    event: str
    detail: str


@dataclass(frozen=True)
class Sample:
    """One robot state as libfranka received it."""
    robot_time: float  # s, libfranka's RobotState.time (the control box's clock)
    q: np.ndarray
    dq: np.ndarray
    tau_j: np.ndarray  # measured link-side joint torque (N m)


@dataclass
class Counters:
    states: int = 0  # distinct robot states read
    commands_applied: int = 0
    commands_rejected: int = 0  # malformed or over the limits: never reached libfranka
    commands_refused: int = 0  # valid, but the core was not armed or in torque control
    torque_starts: int = 0
    watchdog_trips: int = 0
    robot_errors: int = 0
    resets: int = 0
    recoveries: int = 0
    joint_limit_hits: int = 0  # a joint reached a limit of the table (once per approach)


@dataclass
class Status:
    state: State
    robot_mode: str
    control_command_success_rate: float
    robot_time: float
    last_error: str
    counters: Counters = field(default_factory=Counters)


def check_torque(effort: ArrayLike, limits: RobotLimits) -> tuple[np.ndarray | None, str | None]:
    """(torques, None) for a valid command, else (None, why not): ``limits.n_joints`` finite values,
    each within ``limits.tau_max`` (the robot would stop with a reflex beyond them)."""
    try:
        tau = np.asarray(effort, dtype=float).reshape(-1)
    except (TypeError, ValueError) as exc:
        return None, f"not numeric ({exc})"
    if tau.shape != (limits.n_joints,):
        return None, f"expected {limits.n_joints} joint torques, got {tau.size}"
    if not np.all(np.isfinite(tau)):
        bad = [limits.joint_names[i] for i in np.flatnonzero(~np.isfinite(tau))]
        return None, f"non-finite torque (NaN/Inf) for {', '.join(bad)}"
    over = np.flatnonzero(np.abs(tau) > limits.tau_max)
    if over.size:
        what = ", ".join(f"{limits.joint_names[i]} {tau[i]:+.2f} N m (limit {limits.tau_max[i]:g})" for i in over)
        return None, f"over the {limits.name} torque limits: {what}"
    return tau, None


def _seconds(duration: franky.Duration | float) -> float:
    """A franky ``Duration`` (or a number of seconds) in seconds."""
    if isinstance(duration, (int, float)):
        return float(duration)
    return float(duration.to_sec())


def describe_error(error: BaseException) -> str:
    """One line for a libfranka / franky exception: its type and message."""
    text = " ".join(str(error).split()) or "(no message)"
    return f"{type(error).__name__}: {text}"


class FrankaCore:
    """One franky Robot, its torque loop and the states above; thread-safe (see the node)."""

    def __init__(self, robot_ip: str, realtime_config: str, limits: RobotLimits, watchdog_period: float,
                 start_posture: ArrayLike, reset_dynamics_factor: float = 0.1, reset_timeout: float = 30.0,
                 torque_ramp: float = 1.0) -> None:
        if not robot_ip:
            raise ValueError("robot_ip must not be empty")
        if realtime_config not in REALTIME_CONFIGS:
            raise ValueError(f"realtime_config must be one of {tuple(REALTIME_CONFIGS)}, got {realtime_config!r}")
        if not watchdog_period > 0.0:
            raise ValueError(f"watchdog_period must be > 0 s, got {watchdog_period}")
        start = np.asarray(start_posture, dtype=float).reshape(-1)
        if start.shape != (limits.n_joints,) or not np.all(np.isfinite(start)):
            raise ValueError(f"start_posture must be {limits.n_joints} finite joint angles, got {start_posture}")
        outside = np.flatnonzero((start < limits.q_min) | (start > limits.q_max))
        if outside.size:
            raise ValueError("start_posture outside the " + limits.name + " joint limits: " + ", ".join(
                f"{limits.joint_names[i]} {start[i]:+.4f} rad not in [{limits.q_min[i]:g}, {limits.q_max[i]:g}]"
                for i in outside))
        if not 0.0 < reset_dynamics_factor <= 1.0:
            raise ValueError(f"reset_dynamics_factor must be in (0, 1], got {reset_dynamics_factor}")
        if not (math.isfinite(torque_ramp) and torque_ramp > 0.0):
            raise ValueError(f"torque_ramp must be a positive number of N m per cycle, got {torque_ramp}")
        # N m per libfranka cycle: franky's ramp of the commanded torque (SimpleTorqueMotion.max_delta_tau).
        self.torque_ramp = float(torque_ramp)
        self.robot_ip = robot_ip
        self.realtime_config = realtime_config
        self.limits = limits
        self.watchdog_period = float(watchdog_period)
        self.start_posture = start
        self.reset_dynamics_factor = float(reset_dynamics_factor)
        self.reset_timeout = float(reset_timeout)
        self.counters = Counters()
        self.robot = None
        self._lock = threading.RLock()
        self._state = State.ARMED
        self._motion = None
        self._last_error = ""
        self._robot_mode = "unknown"
        self._success_rate = math.nan
        self._robot_time = math.nan
        self._joining = threading.Lock()  # held while the watch thread waits in join_motion
        self._connection = 0  # counts connections: a failed read of an earlier one is no news
        self._at_limit = np.zeros(limits.n_joints, dtype=bool)
        self._state_error = ""  # the last failure to read the robot state, reported once

    # --- connection -----------------------------------------------------------------------
    def connect(self) -> None:
        """Connect to the robot (anew, if connected before); ConnectionError with libfranka's reason when that fails."""
        try:
            robot = franky.Robot(self.robot_ip, realtime_config=REALTIME_CONFIGS[self.realtime_config])
        except Exception as error:  # libfranka's NetworkException, IncompatibleVersionException, RealtimeException
            raise ConnectionError(f"cannot connect to the robot at {self.robot_ip} "
                                  f"(realtime_config={self.realtime_config}): {describe_error(error)}") from None
        with self._lock:
            self.robot = robot
            self._connection += 1

    def close(self) -> None:
        """Stop the torque loop gently (if it runs); the robot holds its posture afterwards."""
        if self.robot is None:
            return
        with self._lock:
            running = self._state == State.TORQUE
            self._state = State.HELD
        if running:
            self._stop_torque_loop()

    @property
    def state(self) -> State:
        return self._state

    # --- commands ---------------------------------------------------------------------------
    def submit(self, effort: ArrayLike) -> tuple[str | None, list[Event]]:
        """Take one torque command: (None, events) if applied, else (why not, events)."""
        tau, reason = check_torque(effort, self.limits)
        with self._lock:
            if reason is not None:
                self.counters.commands_rejected += 1
                return reason, []
            if self._state == State.TORQUE:
                self._motion.set_torque(tau)
                self.counters.commands_applied += 1
                return None, []
            if self._state != State.ARMED:
                self.counters.commands_refused += 1
                return self._refusal(), []
            return self._start_torque_loop(tau)

    def count_malformed(self) -> None:
        """A message that could not even be decoded: rejected like an invalid command."""
        with self._lock:
            self.counters.commands_rejected += 1

    def _refusal(self) -> str:
        if self._state == State.HELD:
            return "refused: the watchdog stopped libfranka's torque loop; call /sim/reset or /franka/recover_from_errors"
        if self._state == State.FAULT:
            return f"refused: libfranka reported an error ({self._last_error}); call /franka/recover_from_errors"
        return "refused: the reset motion runs"

    def _start_torque_loop(self, tau: np.ndarray) -> tuple[str | None, list[Event]]:
        motion = franky.SimpleTorqueMotion(
            initial_torque=tau, signal_timeout=self.watchdog_period, compensate_coriolis=False,
            # franky's ramp of the commanded torque, N m per 1 ms cycle (torque_ramp).
            max_delta_tau=self.torque_ramp)
        try:
            self.robot.move(motion, asynchronous=True)
        except Exception as error:
            return "not applied: libfranka refused to start the torque loop", [self._fault(error)]
        self._motion = motion
        self._state = State.TORQUE
        self.counters.torque_starts += 1
        self.counters.commands_applied += 1
        return None, [Event("torque_start", f"libfranka's torque loop started (watchdog "
                            f"{self.watchdog_period * 1e3:.0f} ms of robot time)")]

    def _fault(self, error: BaseException, motion_errors: str = "") -> Event:
        """Enter ``fault`` for ``error`` (under the lock) and the event that reports it."""
        self._state = State.FAULT
        self._last_error = describe_error(error)
        self.counters.robot_errors += 1
        detail = self._last_error
        if motion_errors and motion_errors != "[]":
            detail += f"; last motion errors {motion_errors}"
        return Event("robot_error", detail + "; motion stays stopped until /franka/recover_from_errors")

    def _motion_errors(self) -> str:
        """libfranka's last_motion_errors, read outside the lock (a read may wait for a state packet)."""
        try:
            return str(self.robot.state.last_motion_errors)
        except Exception:  # unreadable after a lost connection: the exception itself says enough
            return ""

    # --- the torque loop's end ------------------------------------------------------------------
    def watch(self, timeout: float) -> list[Event]:
        """Wait up to ``timeout`` s for the torque loop to end; what its end means, as events."""
        if self._state != State.TORQUE:
            time.sleep(timeout)
            return []
        with self._joining:
            try:
                ended = self.robot.join_motion(timeout)
                error = None
            except Exception as exc:
                ended, error = True, exc
        if not ended:
            return []
        motion_errors = "" if error is None or isinstance(error, franky.TorqueSignalTimeoutException) \
            else self._motion_errors()
        with self._lock:
            if self._state != State.TORQUE:  # a reset or close ended it on purpose
                return []
            if isinstance(error, franky.TorqueSignalTimeoutException):
                self._state = State.HELD
                self.counters.watchdog_trips += 1
                return [Event("watchdog_brake", f"no valid torque command for {self.watchdog_period * 1e3:.0f} ms "
                                                f"of robot time: libfranka's torque loop stopped, the robot holds "
                                                f"its posture; motion resumes after /sim/reset or "
                                                f"/franka/recover_from_errors")]
            if error is not None:
                return [self._fault(error, motion_errors)]
            # Only a TorqueStopMotion ends the loop without an error, and reset and close queue it
            # after leaving ``torque``: this end is unexplained, so the arm stays held.
            self._state = State.HELD
            return [Event("torque_end", "libfranka's torque loop ended without an error; held until "
                                        "/sim/reset or /franka/recover_from_errors")]

    # --- robot state ----------------------------------------------------------------------------
    def read(self) -> tuple[Sample | None, list[Event]]:
        """The newest robot state if it is new since the last call (None if not), and events.

        Outside torque control this waits for the robot's next state packet (libfranka's readOnce,
        one per ms); in torque control it returns the control loop's latest state at once.
        """
        robot, connection = self.robot, self._connection
        try:
            s = robot.state
        except Exception as error:
            return None, self._read_failed(error, connection)
        t = _seconds(s.time)
        with self._lock:
            self._robot_mode = str(s.robot_mode).removeprefix("RobotMode.")
            self._success_rate = float(s.control_command_success_rate)
            self._state_error = ""
            if t == self._robot_time:
                return None, []
            self._robot_time = t
            self.counters.states += 1
        q = np.asarray(s.q, dtype=float)
        return Sample(t, q, np.asarray(s.dq, dtype=float), np.asarray(s.tau_J, dtype=float)), self._limit_events(q)

    def _limit_events(self, q: np.ndarray) -> list[Event]:
        """Each joint that reaches a limit of the table, once until it leaves the margin again. The real
        robot stops before with a reflex (a robot_error); the protocol simulator's joints stop at the limits."""
        lim = self.limits
        at_limit = (q <= lim.q_min + LIMIT_MARGIN) | (q >= lim.q_max - LIMIT_MARGIN)
        new = at_limit & ~self._at_limit
        self._at_limit = at_limit
        if not new.any():
            return []
        events = []
        with self._lock:
            for i in np.flatnonzero(new):
                self.counters.joint_limit_hits += 1
                side = "lower" if q[i] <= lim.q_min[i] + LIMIT_MARGIN else "upper"
                events.append(Event("joint_limit", f"{lim.joint_names[i]} at its {side} limit ({q[i]:+.4f} rad)"))
        return events

    def _read_failed(self, error: BaseException, connection: int) -> list[Event]:
        # libfranka refuses readOnce while a motion is being started or ended by another thread:
        # not a robot error, the next read gets the state.
        if isinstance(error, franky.InvalidOperationException):
            time.sleep(CONTROL_PERIOD)
            return []
        text = describe_error(error)
        with self._lock:
            if connection != self._connection:  # the connection it came from was replaced meanwhile
                return []
            if text == self._state_error:
                time.sleep(0.05)
                return []
            self._state_error = text
            if self._state in (State.FAULT, State.TORQUE, State.RESETTING):
                # In torque control the loop's own end reports it; a fault is reported already.
                return []
            return [self._fault(error)]

    # --- reset and recovery ----------------------------------------------------------------------
    def reset(self) -> tuple[bool, str, list[Event]]:
        """Move to the start posture (the torque loop, if running, is ended first) and re-arm."""
        with self._lock:
            if self._state == State.FAULT:
                return False, self._refusal(), []
            if self._state == State.RESETTING:
                return False, "a reset is already running", []
            running = self._state == State.TORQUE
            self._state = State.RESETTING
        events: list[Event] = []
        try:
            if running:
                self._stop_torque_loop()
            self.robot.relative_dynamics_factor = self.reset_dynamics_factor
            with self._joining:
                self.robot.move(franky.JointMotion(self.start_posture.tolist()), asynchronous=True)
                done = self.robot.join_motion(self.reset_timeout)
                if not done:
                    self.robot.stop()
                    self.robot.join_motion(1.0)
        except Exception as error:
            with self._lock:
                events.append(self._fault(error))
            return False, f"the reset motion failed: {self._last_error}", events
        if not done:
            with self._lock:
                self._state = State.HELD
            return False, f"the reset motion took longer than {self.reset_timeout:g} s and was stopped", events
        with self._lock:
            self._state = State.ARMED
            self.counters.resets += 1
        message = "moved to the start posture " + ", ".join(f"{v:+.3f}" for v in self.start_posture) + " rad"
        events.append(Event("reset", message))
        return True, message, events

    def _stop_torque_loop(self) -> None:
        # A TorqueStopMotion takes over from the running SimpleTorqueMotion without a gap (franky queues
        # it) and ramps the torque into joint damping until the arm rests; Robot.stop() instead ends
        # the loop with a ControlException, which would read as a robot error.
        with self._joining:
            try:
                self.robot.move(franky.TorqueStopMotion(), asynchronous=True)
                self.robot.join_motion(5.0)
            except franky.TorqueSignalTimeoutException:
                pass  # the watchdog came first: the loop has ended all the same

    def recover(self) -> tuple[bool, str, list[Event]]:
        """libfranka's automatic error recovery; on success the core is armed again."""
        with self._lock:
            if self._state in (State.TORQUE, State.RESETTING):
                return False, f"refused while {self._state.value}: nothing to recover", []
        reconnected = ""
        try:
            ok = bool(self.robot.recover_from_errors())
        except Exception as first:
            # After a network error libfranka's connection is gone (every call raises): connect anew,
            # then recover. On a robot that is still unreachable this fails and the core stays in fault.
            try:
                self.connect()
                ok = bool(self.robot.recover_from_errors())
            except Exception as error:
                return False, f"recovery failed: {describe_error(first)}; reconnecting: {describe_error(error)}", []
            reconnected = f" (reconnected after {describe_error(first)})"
        if not ok:
            return False, "libfranka's automatic error recovery did not succeed", []
        with self._lock:
            before = self._state
            self._state = State.ARMED
            self._last_error = ""
            self._state_error = ""
            self.counters.recoveries += 1
        message = (f"recovered from {before.value}{reconnected}: armed, the next valid command starts the "
                   f"torque loop")
        return True, message, [Event("recovered", message)]

    # --- status -----------------------------------------------------------------------------------
    def status(self) -> Status:
        with self._lock:
            return Status(self._state, self._robot_mode, self._success_rate, self._robot_time, self._last_error,
                          Counters(**vars(self.counters)))
