"""The multi-Panda lifting scenes (thesis §8.4.1), built in :mod:`sim_bridge.lift_scene`.

The scene source lives below the sim bridge, which hosts the same scene for the ROS graph
(``sim_bridge/mjcf/*_lift.xml``, :mod:`sim_bridge.lift_sim`); the training environments
(:mod:`clas.envs`) take it from there. This module keeps the names clas has always imported.
"""
from __future__ import annotations

from sim_bridge.lift_scene import (ARMATURE, FINGERS, HAND_BODY, KV, MJCF_DIR, POT_BODY, Q_HOME, SCENES,
                                   LiftLayout, arm_prefix, arm_spec, compile_lift, lift_spec, mount_pose,
                                   reset_lift)

__all__ = ["ARMATURE", "FINGERS", "HAND_BODY", "KV", "MJCF_DIR", "POT_BODY", "Q_HOME", "SCENES", "LiftLayout",
           "arm_prefix", "arm_spec", "compile_lift", "lift_spec", "mount_pose", "reset_lift"]
