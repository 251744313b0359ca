"""Dynamics profiles: the training simulator (``nominal``) and the stand-in for the real robot (``gap``).

``nominal`` is the MuJoCo model as compiled from the one Panda URDF plus the
reflected rotor inertia (armature 0.1 kg m^2 on every joint, as in MuJoCo
Menagerie's Panda), which the URDF lacks. Without it, libfranka's joint
impedance gains are unstable when the torque is held for 1/120 s (the
training control rate: joint 7's D*dt/I exceeds 2) and where joints 1 and 3
line up even at 1 kHz. Armature does not enter gravity, so the robot's
internal Pinocchio model (its gravity compensation) is exact in ``nominal``.

``gap`` plays the real Panda of a sim-to-real deployment. Its physics differ
from what the robot's internal model (and a policy trained in ``nominal``)
assumes, by amounts of the order reported for the Panda (Gaz et al., "Dynamic
identification of the Franka Emika Panda robot", RA-L 2019: Coulomb friction
of a few tenths of N m, viscous friction up to ~0.5 N m s/rad; reflected rotor
inertia ~0.1 kg m^2 on the large joints):

- joint Coulomb friction ``frictionloss`` (N m),
- joint viscous damping (N m s/rad),
- rotor armature, the reflected rotor inertia (kg m^2),
- an unmodelled 0.3 kg payload 2 cm past the TCP (a grasped tool the
  nominal gravity compensation does not know: the arm sags slightly),
- joint-encoder noise on the reported position and velocity,
- a command latency of 3 ms (3 physics steps between command and effect).

``gap_harsh`` plays a worse real robot, at the high end of those figures or past them (our design: in the
graph study every policy that succeeds in ``nominal`` also succeeded on ``gap``):

- Coulomb friction at φ1 of Gaz et al.'s identified sigmoid friction model (their supplementary
  code, ``FI_1``: 0.55, 0.87, 0.64, 1.28, 0.84, 0.30, 0.56 N m), the model's full span from backward to
  forward motion, i.e. twice its ±φ1/2 level about rest: a robot whose friction is double the identified;
- viscous damping twice ``gap``'s;
- an unmodelled 1.0 kg payload 5 cm past the TCP: a third of the Panda's rated 3 kg;
- encoder noise twice ``gap``'s and reported positions quantised to 2π/2^16 rad (a 16-bit encoder;
  our choice, not a published Panda figure);
- the same 3 ms command latency. A policy-level latency belongs to the deployment, not to the arm: the
  policy node's ``action_delay`` and ``policy_eval --action-delay`` (:mod:`policy_node.action_delay`).

The gravity compensation stays nominal in every profile, as on a real robot
with an unknown load. The simulated FR3 (``robot_model="fr3"``) takes the same profiles: its URDF
lacks the rotor inertia as the Panda's does, and the gap's amounts are of the same order.
"""
from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from panda_common.panda_limits import JOINT_NAMES
from panda_common.panda_model import model_frames
from sim_bridge.scenes import arm_addresses, arm_joint_names


@dataclass(frozen=True)
class DynamicsProfile:
    name: str
    frictionloss: tuple[float, ...] | None = None  # N m per joint; None keeps the URDF's
    damping: tuple[float, ...] | None = None  # N m s / rad per joint
    armature: tuple[float, ...] | None = None  # kg m^2 per joint
    payload_mass: float = 0.0  # kg, rigidly attached to the TCP body
    payload_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)  # m, in the TCP frame
    payload_radius: float = 0.03  # m, payload treated as a solid sphere for its inertia
    encoder_noise_q: float = 0.0  # rad, std of the reported joint position
    encoder_noise_qd: float = 0.0  # rad/s, std of the reported joint velocity
    encoder_resolution: float = 0.0  # rad; > 0: the reported position is a multiple of it
    latency_steps: int = 0  # physics steps (1 ms) between a command and its effect

    @property
    def noiseless(self) -> bool:
        """The reported joint state is the simulator's own."""
        return self.encoder_noise_q == 0.0 and self.encoder_noise_qd == 0.0 and self.encoder_resolution == 0.0

    def apply(self, model: mujoco.MjModel) -> None:
        """Change a freshly compiled scene model in place to this profile's physics."""
        _, dadr = arm_addresses(model)
        if self.frictionloss is not None:
            model.dof_frictionloss[dadr] = self.frictionloss
        if self.damping is not None:
            model.dof_damping[dadr] = self.damping
        if self.armature is not None:
            model.dof_armature[dadr] = self.armature
        if self.payload_mass > 0.0:
            tcp_frame = model_frames("panda" if arm_joint_names(model) == JOINT_NAMES else "fr3")[2]
            body = model.body(tcp_frame).id
            if model.body_mass[body] > 0.0:
                raise RuntimeError(f"{tcp_frame} already has a mass; the payload would replace it")
            model.body_mass[body] = self.payload_mass
            model.body_ipos[body] = self.payload_offset
            model.body_inertia[body] = 0.4 * self.payload_mass * self.payload_radius ** 2
        # Derived constants (subtree masses, solver weights) follow the new inertias.
        data = mujoco.MjData(model)
        mujoco.mj_setConst(model, data)


NOMINAL = DynamicsProfile(name="nominal", armature=(0.1,) * 7)
GAP = DynamicsProfile(
    name="gap",
    frictionloss=(0.5, 0.5, 0.4, 0.4, 0.2, 0.2, 0.15),
    damping=(0.4, 0.4, 0.3, 0.3, 0.1, 0.1, 0.05),
    armature=(0.13, 0.13, 0.12, 0.12, 0.08, 0.08, 0.08),
    payload_mass=0.3,
    payload_offset=(0.0, 0.0, 0.02),
    encoder_noise_q=5e-5,
    encoder_noise_qd=2e-3,
    latency_steps=3,
)
# Gaz et al. (RA-L 2019), identified friction: tau_f = FI_1 / (1 + exp(-FI_2 (qd + FI_3))) - const.
GAZ_FRICTION_SPAN = (0.54615, 0.87224, 0.64068, 1.2794, 0.83904, 0.30301, 0.56489)  # FI_1, N m
GAP_HARSH = DynamicsProfile(
    name="gap_harsh",
    frictionloss=GAZ_FRICTION_SPAN,
    damping=tuple(2.0 * d for d in GAP.damping),
    armature=GAP.armature,
    payload_mass=1.0,
    payload_offset=(0.0, 0.0, 0.05),
    payload_radius=0.04,
    encoder_noise_q=2.0 * GAP.encoder_noise_q,
    encoder_noise_qd=2.0 * GAP.encoder_noise_qd,
    encoder_resolution=2.0 * np.pi / 2 ** 16,
    latency_steps=GAP.latency_steps,
)
PROFILES: dict[str, DynamicsProfile] = {p.name: p for p in (NOMINAL, GAP, GAP_HARSH)}


def profile_by_name(name: str) -> DynamicsProfile:
    try:
        return PROFILES[name]
    except KeyError:
        raise ValueError(f"unknown dynamics profile {name!r}; expected one of {tuple(PROFILES)}") from None


def encoder_noise(rng: np.random.Generator, profile: DynamicsProfile, n: int) -> tuple[np.ndarray, np.ndarray]:
    """One sample of position and velocity noise of the joint encoders."""
    if profile.encoder_noise_q == 0.0 and profile.encoder_noise_qd == 0.0:
        return np.zeros(n), np.zeros(n)
    return rng.normal(0.0, profile.encoder_noise_q, n), rng.normal(0.0, profile.encoder_noise_qd, n)
