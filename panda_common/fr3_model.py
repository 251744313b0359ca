"""The one FR3 model of the simulated graph: ``panda_common/robots/fr3.urdf`` prepared for Pinocchio here
and for MuJoCo in :mod:`sim_bridge.robot_spec`, as :mod:`panda_common.panda_model` prepares the Panda's.

The shipped URDF (franky-sim's ``fr3_clean.urdf``) is the bare arm: no hand, no meshes, names
``joint1..7`` / ``link0..8``. The prepared text:

- prefixes every link and joint with ``fr3_`` (``fr3_joint1..7``: the names libfranka's state
  and ``franka_bridge`` use, and :data:`panda_common.fr3_limits.JOINT_NAMES`);
- drops the accelerometer frames and the empty ``base`` link, so ``fr3_link0`` is the root (the
  Panda's root is ``panda_link0``);
- sets each joint's ``<limit>`` to the FCI table of :mod:`panda_common.fr3_limits` (the URDF carries
  franka_description's wider mechanical ranges; the simulated FR3 must stop where the real one's
  interface does, as franky-sim's MuJoCo FR3 does);
- adds the Franka Hand as one rigid link ``fr3_hand`` on the flange (rotated -45 deg about z, as
  franka_description mounts it), with the end-effector inertia libfranka's default model and
  franky-sim use (0.73 kg at (-0.01, 0, 0.03) m; its diagonal inertia), and the TCP frame
  ``fr3_hand_tcp`` 0.1034 m past the flange along z, libfranka's default ``F_T_EE``.

Deviation from the Panda model: no collision or visual geometry (the URDF has no meshes), so the
simulated FR3 touches nothing; only the reach scene hosts it (see :mod:`sim_bridge.scenes`).
The fingers' 2 x 15 g are not modelled (franky-sim's internal model leaves them out too).
"""
from __future__ import annotations

import functools
import xml.etree.ElementTree as ET
from collections.abc import Iterable

import numpy as np
import pinocchio as pin

from panda_common import fr3_limits
from panda_common.robot_models import fr3_urdf_path

TCP_FRAME = "fr3_hand_tcp"
FLANGE_FRAME = "fr3_link8"
BASE_FRAME = "fr3_link0"
HAND_FRAME = "fr3_hand"
HAND_MASS = 0.73  # kg, libfranka's / franky-sim's default end-effector mass
HAND_COM = (-0.01, 0.0, 0.03)  # m, in the hand frame
HAND_INERTIA = (0.001, 0.0025, 0.0017)  # kg m^2, diagonal (franky-sim's ee_inertia)
HAND_YAW = -np.pi / 4  # rad, about the flange's z axis
TCP_OFFSET = 0.1034  # m, along the hand's z axis


def _fmt(values: Iterable[float]) -> str:
    return " ".join(repr(float(v)) for v in values)


@functools.lru_cache(maxsize=1)
def fr3_urdf() -> str:
    """The prepared URDF text shared by Pinocchio and MuJoCo."""
    robot = ET.parse(fr3_urdf_path()).getroot()
    dropped_links = {link.get("name") for link in robot.findall("link")
                     if "accelerometer" in link.get("name", "") or link.get("name") == "base"}
    for link in list(robot.findall("link")):
        if link.get("name") in dropped_links:
            robot.remove(link)
    for joint in list(robot.findall("joint")):
        child, parent = joint.find("child").get("link"), joint.find("parent").get("link")
        if child in dropped_links or parent in dropped_links:
            robot.remove(joint)
    for link in robot.findall("link"):
        link.set("name", "fr3_" + link.get("name"))
    revolute = 0
    for joint in robot.findall("joint"):
        joint.set("name", "fr3_" + joint.get("name"))
        for tag in ("parent", "child"):
            element = joint.find(tag)
            element.set("link", "fr3_" + element.get("link"))
        if joint.get("type") == "revolute":
            i = fr3_limits.JOINT_NAMES.index(joint.get("name"))
            limit = joint.find("limit")
            limit.set("lower", repr(float(fr3_limits.Q_MIN[i])))
            limit.set("upper", repr(float(fr3_limits.Q_MAX[i])))
            limit.set("effort", repr(float(fr3_limits.TAU_MAX[i])))
            limit.set("velocity", repr(float(fr3_limits.QD_MAX[i])))
            # The soft limits and franka_description's extra tags mean nothing to either library.
            for tag in ("safety_controller", "position_based_velocity_limits"):
                for element in joint.findall(tag):
                    joint.remove(element)
            revolute += 1
    if revolute != fr3_limits.N_JOINTS:
        raise RuntimeError(f"the FR3 URDF has {revolute} revolute joints, expected {fr3_limits.N_JOINTS}")
    hand = ET.SubElement(robot, "link", {"name": HAND_FRAME})
    inertial = ET.SubElement(hand, "inertial")
    ET.SubElement(inertial, "origin", {"rpy": "0 0 0", "xyz": _fmt(HAND_COM)})
    ET.SubElement(inertial, "mass", {"value": repr(HAND_MASS)})
    ixx, iyy, izz = HAND_INERTIA
    ET.SubElement(inertial, "inertia", {"ixx": repr(ixx), "ixy": "0.0", "ixz": "0.0", "iyy": repr(iyy),
                                        "iyz": "0.0", "izz": repr(izz)})
    mount = ET.SubElement(robot, "joint", {"name": "fr3_hand_joint", "type": "fixed"})
    ET.SubElement(mount, "parent", {"link": FLANGE_FRAME})
    ET.SubElement(mount, "child", {"link": HAND_FRAME})
    ET.SubElement(mount, "origin", {"rpy": _fmt((0.0, 0.0, HAND_YAW)), "xyz": "0 0 0"})
    ET.SubElement(robot, "link", {"name": TCP_FRAME})
    tcp = ET.SubElement(robot, "joint", {"name": "fr3_hand_tcp_joint", "type": "fixed"})
    ET.SubElement(tcp, "parent", {"link": HAND_FRAME})
    ET.SubElement(tcp, "child", {"link": TCP_FRAME})
    ET.SubElement(tcp, "origin", {"rpy": "0 0 0", "xyz": _fmt((0.0, 0.0, TCP_OFFSET))})
    return ET.tostring(robot, encoding="unicode")


@functools.lru_cache(maxsize=1)
def pinocchio_model() -> pin.Model:
    """Pinocchio model of the FR3 with its hand; read-only by convention."""
    model = pin.buildModelFromXML(fr3_urdf())
    names = tuple(model.names[1:])
    if names != fr3_limits.JOINT_NAMES:
        raise RuntimeError(f"unexpected FR3 joints {names}")
    return model
