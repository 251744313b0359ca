"""The ROS-free simulation core: one Panda scene stepped at 1 kHz by joint torques.

Training environments, the sim-bridge node and the tests all step this class,
so training and deployment run the very same model.

Gravity: like the real Panda (libfranka expects torque commands without
gravity), the simulated robot compensates its own gravity with its internal
model, the nominal Pinocchio model. Commands passed to :meth:`PandaSim.step`
are therefore gravity-free.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from sim_bridge import panda_limits
from sim_bridge.panda_model import PandaKinematics
from sim_bridge.scenes import CAMERA, TCP_SITE, arm_addresses, compile_scene

PHYSICS_DT = 0.001  # s

# Episode sampling ranges (world frame, m). Reach goals lie in front of the
# robot above the table; push boxes start in front of the robot and their
# goals lie on the table at least MIN_PUSH_DISTANCE away.
REACH_GOAL_LOW = np.array([0.30, -0.30, 0.15])
REACH_GOAL_HIGH = np.array([0.65, 0.30, 0.55])
PUSH_BOX_LOW = np.array([0.40, -0.10])
PUSH_BOX_HIGH = np.array([0.55, 0.10])
PUSH_GOAL_LOW = np.array([0.45, -0.25])
PUSH_GOAL_HIGH = np.array([0.70, 0.25])
MIN_PUSH_DISTANCE = 0.10
BOX_MASS_RANGE = (0.2, 0.6)  # kg
BOX_FRICTION_RANGE = (0.3, 0.8)  # sliding friction coefficient


@dataclass
class Episode:
    """What a reset sampled."""
    task: str
    seed: int
    goal: np.ndarray
    q0: np.ndarray
    box_position: np.ndarray | None = None
    box_yaw: float = 0.0
    box_mass: float = 0.0
    box_friction: float = 0.0
    extra: dict = field(default_factory=dict)


class PandaSim:
    """A Panda scene of ``task`` advanced by :meth:`step`, one 1 ms physics step each."""

    def __init__(self, task: str = "reach", seed: int = 0) -> None:
        self.task = task
        self.model = compile_scene(task)
        self.data = mujoco.MjData(self.model)
        self._qadr, self._dadr = arm_addresses(self.model)
        self._robot_model = PandaKinematics()  # the robot's internal (nominal) model
        self._tcp_site = self.model.site(TCP_SITE).id
        self._goal_site = self.model.site("goal").id
        self._box_body = self.model.body("box").id if task == "push" else -1
        self._box_geom = self.model.geom("box").id if task == "push" else -1
        self._tau_applied = np.zeros(panda_limits.N_JOINTS)
        self._renderer: mujoco.Renderer | None = None
        self.episode = self.reset(seed)

    # --- episode -----------------------------------------------------------------
    def reset(self, seed: int | None = None, q0: np.ndarray | None = None) -> Episode:
        seed = int(self.episode.seed + 1 if seed is None else seed)
        rng = np.random.default_rng(seed)
        mujoco.mj_resetData(self.model, self.data)
        q0 = np.array(panda_limits.Q_NEUTRAL if q0 is None else q0, dtype=float)
        self.data.qpos[self._qadr] = q0
        episode = Episode(task=self.task, seed=seed, goal=np.zeros(3), q0=q0.copy())
        if self.task == "reach":
            episode.goal = rng.uniform(REACH_GOAL_LOW, REACH_GOAL_HIGH)
        elif self.task == "push":
            box_xy = rng.uniform(PUSH_BOX_LOW, PUSH_BOX_HIGH)
            while True:
                goal_xy = rng.uniform(PUSH_GOAL_LOW, PUSH_GOAL_HIGH)
                if np.linalg.norm(goal_xy - box_xy) >= MIN_PUSH_DISTANCE:
                    break
            episode.box_yaw = float(rng.uniform(-np.pi / 4, np.pi / 4))
            episode.box_mass = float(rng.uniform(*BOX_MASS_RANGE))
            episode.box_friction = float(rng.uniform(*BOX_FRICTION_RANGE))
            half_height = self.model.geom_size[self._box_geom][2]
            episode.box_position = np.array([box_xy[0], box_xy[1], half_height])
            episode.goal = np.array([goal_xy[0], goal_xy[1], half_height])
            self._set_box(episode)
        self.model.site_pos[self._goal_site][:2] = episode.goal[:2]
        if self.task == "reach":
            self.model.site_pos[self._goal_site] = episode.goal
        self._tau_applied[:] = 0.0
        mujoco.mj_forward(self.model, self.data)
        self.episode = episode
        return episode

    def _set_box(self, episode: Episode) -> None:
        adr = self.model.jnt_qposadr[self.model.body_jntadr[self._box_body]]
        half = episode.box_yaw / 2
        self.data.qpos[adr:adr + 7] = [*episode.box_position, np.cos(half), 0, 0, np.sin(half)]
        # Mass randomization keeps the box a uniform solid: scale its inertia too.
        scale = episode.box_mass / self.model.body_mass[self._box_body]
        self.model.body_mass[self._box_body] = episode.box_mass
        self.model.body_inertia[self._box_body] *= scale
        self.model.geom_friction[self._box_geom][0] = episode.box_friction

    # --- stepping ----------------------------------------------------------------
    def step(self, tau: np.ndarray) -> None:
        """Advance 1 ms with gravity-free joint torques ``tau`` (N m), applied as given."""
        q = self.data.qpos[self._qadr]
        self._tau_applied[:] = tau
        self.data.qfrc_applied[self._dadr] = tau + self._robot_model.gravity(q)
        mujoco.mj_step(self.model, self.data)

    # --- state -------------------------------------------------------------------
    @property
    def time(self) -> float:
        return float(self.data.time)

    @property
    def q(self) -> np.ndarray:
        return self.data.qpos[self._qadr].copy()

    @property
    def qd(self) -> np.ndarray:
        return self.data.qvel[self._dadr].copy()

    @property
    def tau_measured(self) -> np.ndarray:
        """Link-side joint torque: the gravity-free command plus the gravity compensation."""
        return self.data.qfrc_applied[self._dadr].copy()

    @property
    def goal(self) -> np.ndarray:
        return self.episode.goal.copy()

    def tcp_position(self) -> np.ndarray:
        return self.data.site_xpos[self._tcp_site].copy()

    def tcp_rotation(self) -> np.ndarray:
        return self.data.site_xmat[self._tcp_site].reshape(3, 3).copy()

    def box_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Box position (m) and orientation quaternion (w, x, y, z)."""
        if self._box_body < 0:
            raise RuntimeError(f"the {self.task} scene has no box")
        return self.data.xpos[self._box_body].copy(), self.data.xquat[self._box_body].copy()

    def render(self, width: int = 128, height: int = 128, camera: str = CAMERA) -> np.ndarray:
        """RGB image (height, width, 3) uint8 from the scene camera."""
        if self._renderer is None or (self._renderer.width, self._renderer.height) != (width, height):
            if self._renderer is not None:
                self._renderer.close()
            self._renderer = mujoco.Renderer(self.model, height, width)
        self._renderer.update_scene(self.data, camera=camera)
        return self._renderer.render()

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
