"""The two Franka arms the project knows, by name: the Panda (the simulated graph's) and the FR3.

Every node that uses a model picks it by a ``robot_model`` parameter (``panda``, the simulated
graph's default, or ``fr3``) and passes the :class:`RobotLimits` down; the Panda's code paths read
the very arrays of ``panda_common.panda_limits``, so they stay bit-identical.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from collections.abc import Iterable

import numpy as np

from panda_common import fr3_limits, panda_limits

MODELS = ("fr3", "panda")


@dataclass(frozen=True)
class RobotLimits:
    """Joint-space limits of one arm (SI units, per joint in ``joint_names`` order)."""
    name: str
    joint_names: tuple[str, ...]
    q_min: np.ndarray
    q_max: np.ndarray
    qd_max: np.ndarray
    tau_max: np.ndarray
    tau_rate_max: float  # N m / s
    q_neutral: np.ndarray
    source: str
    qdd_max: np.ndarray  # rad/s^2
    qddd_max: np.ndarray  # rad/s^3

    @property
    def n_joints(self) -> int:
        return len(self.joint_names)


def limits_for(model: str) -> RobotLimits:
    """The limits of ``model`` (one of :data:`MODELS`); ValueError for any other name."""
    if model == "fr3":
        m, source = fr3_limits, "Franka Robotics, Limits for Franka Research 3 (libfranka 0.21 docs)"
    elif model == "panda":
        m, source = panda_limits, "libfranka 0.9.2, Robot and interface specifications (Panda)"
    else:
        raise ValueError(f"unknown robot model {model!r} (known: {', '.join(MODELS)})")
    return _LIMITS[model] if model in _LIMITS else _LIMITS.setdefault(model, RobotLimits(
        model, m.JOINT_NAMES, m.Q_MIN, m.Q_MAX, m.QD_MAX, m.TAU_MAX, m.TAU_RATE_MAX, m.Q_NEUTRAL, source,
        m.QDD_MAX, m.QDDD_MAX))


_LIMITS: dict[str, RobotLimits] = {}


def model_from_joint_names(names: Iterable[str]) -> str:
    """The model whose joints ``names`` (e.g. of a /joint_states message or a bag) are; ValueError
    when they are no model's seven joints."""
    names = tuple(names)
    for model in MODELS:
        if set(limits_for(model).joint_names) <= set(names):
            return model
    raise ValueError(f"joint names {list(names)} are neither the Panda's nor the FR3's")


def fr3_urdf_path() -> Path:
    """The FR3's URDF shipped with panda_common (source: franky-sim 1.0.4's ``fr3_clean.urdf``,
    generated from frankarobotics/franka_description; see ``panda_common/robots/SOURCE.md``)."""
    from panda_common.paths import data_path
    path = data_path("panda_common", "robots", "fr3.urdf")
    if not path.is_file():
        raise FileNotFoundError(f"the FR3 URDF is missing: {path}")
    return path
