"""The multi-Panda lifting scenes of thesis §8.4.1: the MJCF worlds ``sim_bridge/mjcf/*_lift.xml`` with N copies of the one Panda.

One scene source for training and the graph: :mod:`clas.envs` builds it with ``actuation="velocity"``
(the thesis's joint-velocity environments), the sim bridge (:mod:`sim_bridge.lift_sim`) with
``actuation="torque"`` (no actuators: the arms take gravity-free joint torques from their controllers,
as the single-arm bridge's Panda does). Both reset through :func:`reset_lift`, so one seed gives one
initial state in both.

Each arm is the project's Panda (:func:`sim_bridge.robot_spec.mujoco_robot_spec`, the URDF Pinocchio
reads), changed as the thesis changed robosuite's: "We remove the gripper fingers to avoid unwanted
collisions" (the finger bodies are deleted) and the handle is held by a connect constraint declared in
the scene's XML. Collision uses primitives instead of the URDF's meshes (the meshes stay, visual only):
one capsule per link segment between consecutive joint origins and one across the hand, so that a
two-arm environment step stays near 1 ms (``test/benchmarks/bench_clas_env.py``). The capsules are a
coarse hull of the links; arms do not collide with each other (their collision bits exclude it, see
``sim_bridge/mjcf/lift_common.xml``), a simplification: in the home postures they are 0.5 m or more apart.

Joint-velocity control (thesis B.3.2.1: "The environments we used are based on joint velocity control
action spaces") is MuJoCo's velocity actuator per joint, force = kv (qd_target - qd), clamped to the
Panda's torque limits, on an arm whose links are gravity-compensated (``gravcomp``), as the Panda's
own controller compensates gravity outside the user torque. The pot's weight is carried by the
actuators. Every joint gets the rotor armature 0.1 kg m^2 of :mod:`sim_bridge.profiles`' nominal profile.
"""
from __future__ import annotations

import warnings

import mujoco
import numpy as np

from panda_common.panda_limits import JOINT_NAMES, N_JOINTS, Q_MAX, Q_MIN, QD_MAX, TAU_MAX
from panda_common.panda_model import BASE_FRAME, TCP_FRAME
from panda_common.paths import data_path
from sim_bridge.robot_spec import mujoco_robot_spec

MJCF_DIR = data_path("sim_bridge", "mjcf")
SCENES: dict[str, tuple[str, int]] = {"dual-arm-lift": ("dual_arm_lift.xml", 2),
                                      "four-arm-lift": ("four_arm_lift.xml", 4)}
HAND_BODY = "panda_hand"
POT_BODY = "pot"
# Home posture: the TCP 0.50 m in front of the base and 0.08 m above its plane, pointing down
# (solved once by damped least squares on joints 2, 4, 6; joints 1, 3, 5 at 0 keep the arm in the
# base's x-z plane). The scenes' XML places bases and grip points for exactly this posture.
Q_HOME = np.array([0.0, 0.3236, 0.0, -2.3936, 0.0, 2.7172, np.pi / 4])
Q_HOME.setflags(write=False)
ARMATURE = 0.1  # kg m^2, sim_bridge.profiles' nominal rotor armature
# Velocity gains (N m s / rad): a time constant (I + armature) / kv of 10-30 ms on every joint in the
# home posture; the thesis (robosuite's JV controller) gives no gains we could carry over.
KV = np.array([60.0, 60.0, 40.0, 40.0, 10.0, 10.0, 8.0])
KV.setflags(write=False)
# Collision capsules: (body, radius) on the segment from the body's origin to its child's origin,
# which is where the link's shell runs between the two joint axes.
_SEGMENT_RADII = {"panda_link2": 0.065, "panda_link3": 0.06, "panda_link4": 0.055,
                  "panda_link6": 0.05, "panda_link7": 0.045}
_ARM_CONTYPE, _ARM_CONAFFINITY = 2, 1
FINGERS = ("panda_leftfinger", "panda_rightfinger")


def arm_prefix(index: int) -> str:
    return f"arm_{index}/"


def arm_spec() -> mujoco.MjSpec:
    """The Panda as the lifting scenes use it: no fingers, primitive collision, gravity-compensated links."""
    spec = mujoco_robot_spec()
    for name in FINGERS:
        spec.delete(spec.body(name))
    for body in spec.bodies:
        if body.name == "world":
            continue
        body.gravcomp = 1.0
        for geom in list(body.geoms):
            if geom.contype or geom.conaffinity:  # the URDF's collision meshes
                spec.delete(geom)
    for body in spec.bodies:
        radius = _SEGMENT_RADII.get(body.name)
        if radius is None:
            continue
        children = list(body.bodies)
        if len(children) != 1:
            raise RuntimeError(f"{body.name}: expected one child link, found {len(children)}")
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[radius, 0, 0],
                      fromto=[0, 0, 0, *children[0].pos], contype=_ARM_CONTYPE, conaffinity=_ARM_CONAFFINITY,
                      group=3, rgba=[0.2, 0.6, 0.9, 0.3])
    # The hand: 0.2 m wide across its y axis, about 0.06 m deep, the finger stubs gone.
    spec.body(HAND_BODY).add_geom(type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[0.03, 0, 0],
                                  fromto=[0, -0.08, 0.045, 0, 0.08, 0.045], contype=_ARM_CONTYPE,
                                  conaffinity=_ARM_CONAFFINITY, group=3, rgba=[0.2, 0.6, 0.9, 0.3])
    for joint in spec.joints:
        joint.armature = ARMATURE
    return spec


ACTUATIONS = ("velocity", "torque")
TABLE_TOP_Z = 0.0  # m, sim_bridge/mjcf/lift_common.xml
INIT_NOISE = 0.02  # rad, robosuite's default initialisation-noise magnitude


def lift_spec(scene: str, actuation: str = "velocity") -> mujoco.MjSpec:
    """Editable spec of a lifting scene with its arms (not compiled): ``velocity``, each joint with its
    velocity actuator (the training environments); ``torque``, no actuators (the joint torques go in
    as applied forces, clamped by the robot side, :mod:`sim_bridge.robot_side`)."""
    if scene not in SCENES:
        raise ValueError(f"unknown scene {scene!r}; expected one of {tuple(SCENES)}")
    if actuation not in ACTUATIONS:
        raise ValueError(f"unknown actuation {actuation!r}; expected one of {ACTUATIONS}")
    filename, n_arms = SCENES[scene]
    world = mujoco.MjSpec.from_file(str(MJCF_DIR / filename))
    for i in range(n_arms):
        arm = arm_spec()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # MuJoCo only warns about saving attached specs
            world.frame(f"mount_{i}").attach_body(arm.body(BASE_FRAME), arm_prefix(i), "")
        if actuation == "torque":
            continue
        for j, joint in enumerate(JOINT_NAMES):
            act = world.add_actuator(name=f"{arm_prefix(i)}v{j + 1}", target=f"{arm_prefix(i)}{joint}",
                                     trntype=mujoco.mjtTrn.mjTRN_JOINT)
            act.set_to_velocity(kv=float(KV[j]))
            act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
            act.ctrlrange = [-float(QD_MAX[j]), float(QD_MAX[j])]
            act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
            act.forcerange = [-float(TAU_MAX[j]), float(TAU_MAX[j])]
    return world


def compile_lift(scene: str, actuation: str = "velocity") -> mujoco.MjModel:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        return lift_spec(scene, actuation).compile()


class LiftLayout:
    """Addresses of one compiled lifting scene: per arm its qpos/dof/actuator indices and TCP body."""

    def __init__(self, model: mujoco.MjModel, n_arms: int) -> None:
        self.n_arms = n_arms
        self.qpos = np.array([[model.jnt_qposadr[model.joint(arm_prefix(i) + j).id] for j in JOINT_NAMES]
                              for i in range(n_arms)])
        self.dof = np.array([[model.jnt_dofadr[model.joint(arm_prefix(i) + j).id] for j in JOINT_NAMES]
                             for i in range(n_arms)])
        # A torque-driven scene has no actuators (an empty (n_arms, 0) array).
        self.actuators = np.array([[model.actuator(f"{arm_prefix(i)}v{k + 1}").id for k in range(len(JOINT_NAMES))]
                                   if model.nu else [] for i in range(n_arms)], dtype=int)
        self.tcp = np.array([model.body(arm_prefix(i) + TCP_FRAME).id for i in range(n_arms)])
        self.welds = np.array([model.equality(f"weld_{i}").id for i in range(n_arms)])
        self.pot = model.body(POT_BODY).id
        joint = model.joint("pot_joint")
        self.pot_qpos = int(model.jnt_qposadr[joint.id])
        self.pot_dof = int(model.jnt_dofadr[joint.id])
        self.weld_anchor_pot = model.eq_data[self.welds, 0:3].copy()  # the grip points, as the XML has them


def mount_pose(model: mujoco.MjModel, arm: int) -> tuple[np.ndarray, np.ndarray]:
    """World position (m) and rotation matrix of arm ``arm``'s base (``panda_link0``): its mount frame."""
    body = model.body(arm_prefix(arm) + BASE_FRAME)
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    return data.xpos[body.id].copy(), data.xmat[body.id].reshape(3, 3).copy()


def reset_lift(model: mujoco.MjModel, data: mujoco.MjData, layout: LiftLayout, rng: np.random.Generator,
               init_noise: float = INIT_NOISE) -> None:
    """One episode's initial state: the pot at rest on the table, every arm at Q_HOME plus uniform noise of
    ``init_noise`` rad per joint drawn from ``rng`` (arm 0's seven values first), and each weld's TCP-side
    anchor set to where the grip point is, so the constraint holds exactly at the start."""
    mujoco.mj_resetData(model, data)
    data.qpos[layout.pot_qpos:layout.pot_qpos + 7] = [0.0, 0.0, TABLE_TOP_Z, 1.0, 0.0, 0.0, 0.0]
    for i in range(layout.n_arms):
        noise = rng.uniform(-init_noise, init_noise, N_JOINTS)
        data.qpos[layout.qpos[i]] = np.clip(Q_HOME + noise, Q_MIN, Q_MAX)
    mujoco.mj_kinematics(model, data)
    pot_pos, pot_rot = data.xpos[layout.pot], data.xmat[layout.pot].reshape(3, 3)
    for i, eq in enumerate(layout.welds):
        grip = pot_pos + pot_rot @ layout.weld_anchor_pot[i]
        tcp_rot = data.xmat[layout.tcp[i]].reshape(3, 3)
        model.eq_data[eq, 3:6] = tcp_rot.T @ (grip - data.xpos[layout.tcp[i]])
    mujoco.mj_forward(model, data)


def canonical_quat(q: np.ndarray) -> np.ndarray:
    """q and -q are the same rotation; w >= 0 makes an observation single-valued."""
    return -q if q[0] < 0 else q
