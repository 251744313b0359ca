"""Parameters of the sim_bridge node and their validation (ROS-free, so tests can check it).

Names, defaults and ranges come from the node's schema, ``sim_bridge/parameters.yaml``.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from panda_common.parameters import schema_for

SCHEMA = schema_for("sim_bridge")
_DEFAULTS = SCHEMA.defaults()


@dataclass
class BridgeConfig:
    """The bridge's settings; ``task`` follows the episodes /sim/reset starts."""
    task: str = _DEFAULTS["task"]
    profile: str = _DEFAULTS["profile"]
    robot_model: str = _DEFAULTS["robot_model"]
    seed: int = _DEFAULTS["seed"]
    n_obstacles: int = _DEFAULTS["n_obstacles"]
    obstacle_layout: str = _DEFAULTS["obstacle_layout"]
    obstacle_shapes: tuple[str, ...] = tuple(_DEFAULTS["obstacle_shapes"])
    mode: str = _DEFAULTS["mode"]
    camera_rate: float = _DEFAULTS["camera_rate"]
    image_width: int = _DEFAULTS["image_width"]
    image_height: int = _DEFAULTS["image_height"]
    watchdog_period: float = _DEFAULTS["watchdog_period"]
    brake_damping: tuple[float, ...] = tuple(_DEFAULTS["brake_damping"])
    ground_truth_rate: float = _DEFAULTS["ground_truth_rate"]
    status_rate: float = _DEFAULTS["status_rate"]
    lockstep_resend_timeout: float = _DEFAULTS["lockstep_resend_timeout"]
    # Lockstep controllers that stamp each command with the stamp of the joint
    # state it answers get exactly one step per state, even when a state was
    # republished and answered twice.
    lockstep_require_stamp: bool = _DEFAULTS["lockstep_require_stamp"]
    report_period: float = _DEFAULTS["report_period"]
    clock_rate: float = _DEFAULTS["clock_rate"]
    take_wait: str = _DEFAULTS["take_wait"]

    def validate(self) -> BridgeConfig:
        """Raise ValueError naming every bad parameter (one line); return self when all are good."""
        checked = SCHEMA.config(dataclasses.asdict(self))
        for name, value in dataclasses.asdict(checked).items():
            setattr(self, name, value)
        return self

