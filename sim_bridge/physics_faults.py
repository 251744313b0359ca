"""Physics faults of the MuJoCo scene, checked after every 1 ms step.

MuJoCo meets a blow-up (NaN, Inf or huge position, velocity or acceleration) by resetting its data
to the model's reference configuration and going on, with only a warning counter and a log line to
show for it: sim time jumps back, the arm stands in the zero posture, and whatever runs on top
carries on from a state that never followed from the last one. A full contact or constraint
buffer drops contacts silently, and an arena too small for what the contacts then need stops the
step with an engine error (``mujoco.FatalError``, the stack overflowing) mid-way. This module turns each of those, and speeds no torque-limited
Panda or pushed box can reach, into a :class:`PhysicsFault` that the caller acts on
(:class:`sim_bridge.simulation.PandaSim` restores the last good state and holds the episode as
faulted; :class:`sim_bridge.bridge_core.BridgeCore` brakes the arm and reports ``sim_unstable``).
"""
from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

# Warnings that mean the step's result cannot be trusted (mujoco.mjtWarning).
WATCHED_WARNINGS: dict[int, str] = {
    int(mujoco.mjtWarning.mjWARN_BADQACC): "NaN, Inf or huge acceleration (MuJoCo reset its data)",
    int(mujoco.mjtWarning.mjWARN_BADQVEL): "NaN, Inf or huge velocity (MuJoCo reset its data)",
    int(mujoco.mjtWarning.mjWARN_BADQPOS): "NaN, Inf or huge position (MuJoCo reset its data)",
    int(mujoco.mjtWarning.mjWARN_CONTACTFULL): "contact buffer full (contacts were dropped)",
    int(mujoco.mjtWarning.mjWARN_CNSTRFULL): "constraint buffer full (constraints were dropped)",
    int(mujoco.mjtWarning.mjWARN_BADCTRL): "NaN, Inf or huge control",
}
# Speeds no healthy step produces. Hinge joints: 100 rad/s, about twice the fastest joint seen with
# random full-scale torques held 16 ms on the unloaded arm (joint 7: 53 rad/s, 20x its QD_MAX, which
# a controller never commands); a pushed or dropped box moves well under 2 m/s, so 10 m/s is a fling.
MAX_HINGE_SPEED = 100.0  # rad/s
MAX_FREE_LINEAR_SPEED = 10.0  # m/s
MAX_FREE_ANGULAR_SPEED = 200.0  # rad/s


@dataclass(frozen=True)
class PhysicsFault:
    """What went wrong at sim time ``time`` (s, the last good step's end)."""
    kind: str  # "warning", "engine_error", "time_jump", "non_finite" or "speed"
    detail: str
    time: float

    def describe(self) -> str:
        return f"physics fault at t = {self.time:.3f} s ({self.kind}): {self.detail}"


def speed_limits(model: mujoco.MjModel) -> np.ndarray:
    """Per-DOF speed bound (nv,) from each DOF's joint type."""
    limits = np.full(model.nv, MAX_HINGE_SPEED)
    for j in range(model.njnt):
        adr, kind = int(model.jnt_dofadr[j]), int(model.jnt_type[j])
        if kind == mujoco.mjtJoint.mjJNT_FREE:
            limits[adr:adr + 3] = MAX_FREE_LINEAR_SPEED
            limits[adr + 3:adr + 6] = MAX_FREE_ANGULAR_SPEED
        elif kind == mujoco.mjtJoint.mjJNT_BALL:
            limits[adr:adr + 3] = MAX_FREE_ANGULAR_SPEED
        elif kind == mujoco.mjtJoint.mjJNT_SLIDE:
            limits[adr] = MAX_FREE_LINEAR_SPEED
    return limits


class PhysicsMonitor:
    """Checks one scene's data after each step; cheap enough for every training step (a few us)."""

    def __init__(self, model: mujoco.MjModel) -> None:
        self._names = [(model.joint(j).name or f"joint {j}", int(model.jnt_dofadr[j])) for j in range(model.njnt)]
        self._limits = speed_limits(model)
        self._seen = np.zeros(len(mujoco.MjData(model).warning.number), dtype=int)

    def reset(self, data: mujoco.MjData) -> None:
        """A new episode (after ``mj_resetData``): every warning so far is the last episode's."""
        self._seen = np.array(data.warning.number, dtype=int)

    def engine_error(self, data: mujoco.MjData, error: Exception, last_good_time: float) -> PhysicsFault:
        """The fault of a step MuJoCo stopped with ``error``, naming the warnings it raised on the way."""
        detail = str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
        warned = self.check(data, float("nan"), last_good_time)  # takes the step's warnings off the books
        if warned is not None and warned.kind == "warning":
            detail = f"{detail} (after: {warned.detail})"
        return PhysicsFault("engine_error", f"MuJoCo stopped the step: {detail}", last_good_time)

    def check(self, data: mujoco.MjData, expected_time: float, last_good_time: float) -> PhysicsFault | None:
        """The first fault found in ``data`` after a step that should have ended at ``expected_time``."""
        # Every 1 ms step of the bridge runs this: ndarray methods, not numpy's slower module functions.
        counts = data.warning.number
        if (counts != self._seen).any():  # the counters only grow between resets
            new = np.flatnonzero(counts > self._seen)
            self._seen = np.array(counts, dtype=int)
            watched = [WATCHED_WARNINGS[int(w)] for w in new if int(w) in WATCHED_WARNINGS]
            if watched:
                return PhysicsFault("warning", "; ".join(watched), last_good_time)
        if abs(data.time - expected_time) > 1e-9:  # n substeps sum to the step within a few ulps
            return PhysicsFault("time_jump", f"sim time went to {data.time:.4f} s instead of {expected_time:.4f} s",
                                last_good_time)
        speed = np.abs(data.qvel)
        if not (speed <= self._limits).all():  # NaN fails the comparison too
            if not (np.isfinite(data.qpos).all() and np.isfinite(data.qvel).all()):
                return PhysicsFault("non_finite", "non-finite position or velocity", last_good_time)
            dof = int(np.argmax(speed / self._limits))
            joint = max((adr, name) for name, adr in self._names if adr <= dof)[1]
            return PhysicsFault("speed", f"{joint} (DOF {dof}) at {speed[dof]:.1f}, above the bound "
                                f"{self._limits[dof]:g} (m/s or rad/s)", last_good_time)
        if not np.isfinite(data.qpos).all():
            return PhysicsFault("non_finite", "non-finite position", last_good_time)
        return None
