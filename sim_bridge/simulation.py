"""The ROS-free simulation core: one Panda scene stepped at 1 kHz by joint torques.

Training environments, the sim-bridge node and the tests all step this class,
so training and deployment run the very same model.

Gravity: like the real Panda (libfranka expects torque commands without
gravity), the simulated robot compensates its own gravity with its internal
model, the nominal Pinocchio model. Commands passed to :meth:`PandaSim.step`
are therefore gravity-free.

Measured and true state: :attr:`PandaSim.q`, :attr:`PandaSim.qd` and
:attr:`PandaSim.tau_measured` are what the robot reports (with the profile's
encoder noise, sampled once per step); :attr:`PandaSim.q_true`,
:attr:`PandaSim.qd_true`, :meth:`tcp_position`, :meth:`tcp_rotation`,
:meth:`box_pose`, :meth:`obstacles` and :meth:`in_collision_with_obstacle`
are ground truth, for evaluation, labels and rewards only. In ``nominal``
measured and true state are equal. The robot's gravity compensation uses the
measured position, as a real robot's does.

Dynamics profiles (``profile=``): see :mod:`sim_bridge.profiles`. The command
latency of a profile is a queue inside :meth:`PandaSim.step`, so training,
the node and replays all see the same delayed response.
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import mujoco
import numpy as np

from panda_common.robot_models import RobotLimits, limits_for
from sim_bridge import obstacles as obstacle_sampling
from panda_common.panda_model import PandaKinematics
from sim_bridge.physics_faults import PhysicsFault, PhysicsMonitor
from sim_bridge.profiles import DynamicsProfile, encoder_noise, profile_by_name
from sim_bridge.scenes import CAMERA, TCP_SITE, arm_addresses, compile_scene

PHYSICS_DT = 0.001  # s

# Episode sampling ranges (world frame, m). Reach goals lie in front of the
# robot above the table. Push boxes start in front of the hand's start position
# and their goals lie on the table PUSH_DISTANCE_RANGE further on, within
# PUSH_BEARING_MAX of straight ahead (+x): a push away from the robot, as the
# thesis's predefined goal area in front of the robot. Goals anywhere around the
# box (any direction, 10 cm or more) ask the hand to circle
# the box and pull it back towards the base; 550 k steps of PPO learned none of
# it (0 %).
REACH_GOAL_LOW = np.array([0.30, -0.30, 0.15])
REACH_GOAL_HIGH = np.array([0.65, 0.30, 0.55])
# The obstacle scene's goal is fixed, as the thesis fixes it (chapter 7.4: "we could fix the goal
# in the current experiments"); only the obstacles are re-sampled. 0.45 m from the start TCP, in
# front of and below it. With a goal re-sampled every episode, 20-40 k steps of TD3 reached none.
OBSTACLE_GOAL = np.array([0.65, 0.0, 0.20])
PUSH_BOX_LOW = np.array([0.42, -0.08])
PUSH_BOX_HIGH = np.array([0.50, 0.08])
PUSH_DISTANCE_RANGE = (0.10, 0.20)
PUSH_BEARING_MAX = np.pi / 4  # rad
BOX_MASS_RANGE = (0.2, 0.6)  # kg
BOX_FRICTION_RANGE = (0.3, 0.8)  # sliding friction coefficient
# Push episodes start with the hand low behind the box region, pointing down as in Q_NEUTRAL:
# TCP at (0.35, 0, 0.15) m (damped least-squares IK from Q_NEUTRAL, orientation kept, joint 4
# 0.19 rad from its limit). From Q_NEUTRAL (TCP 0.49 m high) 400 k steps of PPO learned to move
# away from the box rather than find it (the thesis's real robot also started its pushes at the box).
PUSH_Q0 = np.array([0.0, -0.2330, 0.0, -2.8806, 0.0, 2.6476, 0.7854])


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


def _as_slice(addresses: np.ndarray) -> slice | np.ndarray:
    if np.all(np.diff(addresses) == 1):
        return slice(int(addresses[0]), int(addresses[-1]) + 1)
    return addresses


class PandaSim:
    """A Panda scene of ``task`` advanced by :meth:`step`, one 1 ms physics step each.

    ``profile``: "nominal" (the training simulator) or "gap" (the stand-in for
    the real robot), or a :class:`~sim_bridge.profiles.DynamicsProfile`.
    ``n_obstacles``: 1 to 3, ``obstacle_layout`` (:data:`sim_bridge.obstacles.LAYOUTS`) and
    ``obstacle_shapes`` (a subset of :data:`sim_bridge.obstacles.KINDS`), used by the ``obstacle`` task only. ``mujoco_timestep``: MuJoCo's
    step instead of the scene's (it must divide the 1 ms physics step). ``robot_model``: the
    arm, ``panda`` or ``fr3`` (:mod:`panda_common.fr3_model`; the reach scene only), with the same
    actuation (gravity-free joint torques, gravity compensated by the arm's own Pinocchio model)
    and the same TCP site.
    """

    def __init__(self, task: str = "reach", seed: int = 0, profile: str | DynamicsProfile = "nominal",
                 n_obstacles: int = 1, mujoco_timestep: float | None = None, robot_model: str = "panda",
                 obstacle_layout: str = "centred",
                 obstacle_shapes: tuple[str, ...] = obstacle_sampling.KINDS) -> None:
        self.task = task
        self.robot_model = robot_model
        self.limits: RobotLimits = limits_for(robot_model)
        self.profile = profile_by_name(profile) if isinstance(profile, str) else profile
        if task == "obstacle" and not 1 <= n_obstacles <= obstacle_sampling.MAX_OBSTACLES:
            raise ValueError(f"n_obstacles must be 1..{obstacle_sampling.MAX_OBSTACLES}, got {n_obstacles}")
        self.n_obstacles = int(n_obstacles) if task == "obstacle" else 0
        if obstacle_layout not in obstacle_sampling.LAYOUTS:
            raise ValueError(f"obstacle_layout must be one of {', '.join(obstacle_sampling.LAYOUTS)}, "
                             f"got {obstacle_layout!r}")
        self.obstacle_layout = obstacle_layout
        self.obstacle_shapes = obstacle_sampling.check_shapes(obstacle_shapes)
        # The Panda's call stays compile_scene(task): tests stand in their own one-argument scenes.
        self.model = compile_scene(task) if robot_model == "panda" else compile_scene(task, robot_model)
        if mujoco_timestep is not None:  # another MuJoCo step than the scene's (contact_stress compares them)
            self.model.opt.timestep = float(mujoco_timestep)
        self.profile.apply(self.model)
        self.data = mujoco.MjData(self.model)
        self._qadr, self._dadr = arm_addresses(self.model)
        # Slices where the addresses are contiguous (always, for the Panda): training steps the
        # physics 1000 times per simulated second and fancy indexing costs several us a step.
        self._qsl, self._dsl = _as_slice(self._qadr), _as_slice(self._dadr)
        self._noiseless = self.profile.noiseless
        self._robot_model = PandaKinematics(robot_model=robot_model)  # the robot's internal (nominal) model
        self._tcp_site = self.model.site(TCP_SITE).id
        self._goal_site = self.model.site("goal").id
        self._box_body = self.model.body("box").id if task == "push" else -1
        self._box_geom = self.model.geom("box").id if task == "push" else -1
        self._slots = obstacle_sampling.ObstacleSlots(self.model) if task == "obstacle" else None
        # Counts the changes of the model itself (obstacle sizes and colours are written into it at
        # each reset): a copy of the model elsewhere (the bridge's render process) is stale when it differs.
        self.model_version = 0
        self._obstacles: list[obstacle_sampling.Obstacle] = []
        self._arm_bodies = frozenset(
            int(self.model.jnt_bodyid[self.model.joint(name).id]) for name in self.limits.joint_names)
        self._arm_geoms = frozenset(
            g for g in range(self.model.ngeom)
            if self._is_arm_body(int(self.model.geom_bodyid[g])))
        self._tau_applied = np.zeros(self.limits.n_joints)
        self._pending: deque[np.ndarray] = deque()
        self._q_meas = np.zeros(self.limits.n_joints)
        self._qd_meas = np.zeros(self.limits.n_joints)
        self._noise_rng = np.random.default_rng(0)
        self._renderer: mujoco.Renderer | None = None
        self._render_data: mujoco.MjData | None = None
        # A scene may step MuJoCo finer than the 1 ms physics step (the push scene: 0.5 ms, see push.xml).
        self._substeps = int(round(PHYSICS_DT / self.model.opt.timestep))
        if self._substeps < 1 or abs(self._substeps * self.model.opt.timestep - PHYSICS_DT) > 1e-12:
            raise ValueError(f"the {task} scene's timestep {self.model.opt.timestep} s does not divide {PHYSICS_DT} s")
        self._monitor = PhysicsMonitor(self.model)
        self._good_qpos = np.zeros(self.model.nq)
        self._good_qvel = np.zeros(self.model.nv)
        self._mocap = (self.data.mocap_pos.copy(), self.data.mocap_quat.copy())
        self.fault: PhysicsFault | None = None
        self.faults = 0
        self.episode = self.reset(seed)

    def _is_arm_body(self, body: int) -> bool:
        """True for panda_link1 and every body it carries (hand, fingers, payload)."""
        while body > 0:
            if body in self._arm_bodies:
                return True
            body = int(self.model.body_parentid[body])
        return False

    # --- episode -----------------------------------------------------------------
    def reset(self, seed: int | None = None, q0: np.ndarray | None = None) -> Episode:
        seed = int(self.episode.seed + 1 if seed is None else seed)
        rng = np.random.default_rng(seed)
        mujoco.mj_resetData(self.model, self.data)
        if q0 is None:
            q0 = PUSH_Q0 if self.task == "push" else self.limits.q_neutral
        q0 = np.array(q0, dtype=float)
        self.data.qpos[self._qadr] = q0
        episode = Episode(task=self.task, seed=seed, goal=np.zeros(3), q0=q0.copy())
        if self.task == "reach":
            episode.goal = rng.uniform(REACH_GOAL_LOW, REACH_GOAL_HIGH)
        elif self.task == "push":
            box_xy = rng.uniform(PUSH_BOX_LOW, PUSH_BOX_HIGH)
            distance = rng.uniform(*PUSH_DISTANCE_RANGE)
            bearing = rng.uniform(-PUSH_BEARING_MAX, PUSH_BEARING_MAX)
            goal_xy = box_xy + distance * np.array([np.cos(bearing), np.sin(bearing)])
            episode.box_yaw = float(rng.uniform(-np.pi / 4, np.pi / 4))
            episode.box_mass = float(rng.uniform(*BOX_MASS_RANGE))
            episode.box_friction = float(rng.uniform(*BOX_FRICTION_RANGE))
            half_height = self.model.geom_size[self._box_geom][2]
            episode.box_position = np.array([box_xy[0], box_xy[1], half_height])
            episode.goal = np.array([goal_xy[0], goal_xy[1], half_height])
            self._set_box(episode)
        elif self.task == "obstacle":
            self._sample_obstacle_episode(rng, episode)
        self.model.site_pos[self._goal_site][:2] = episode.goal[:2]
        if self.task in ("reach", "obstacle"):
            self.model.site_pos[self._goal_site] = episode.goal
        self._tau_applied[:] = 0.0
        # Commands still in flight are lost with the episode.
        self._pending = deque(np.zeros(self.limits.n_joints) for _ in range(self.profile.latency_steps))
        self._noise_rng = np.random.default_rng([seed, 1])
        mujoco.mj_forward(self.model, self.data)
        self._measure()
        self._monitor.reset(self.data)
        self._mocap = (self.data.mocap_pos.copy(), self.data.mocap_quat.copy())
        self.fault, self.faults = None, 0
        self.episode = episode
        return episode

    def _sample_obstacle_episode(self, rng: np.random.Generator, episode: Episode) -> None:
        mujoco.mj_kinematics(self.model, self.data)
        start = self.data.site_xpos[self._tcp_site].copy()
        goal = OBSTACLE_GOAL.copy()
        while True:
            placed = obstacle_sampling.sample_obstacles(rng, start, goal, self.n_obstacles,
                                                        layout=self.obstacle_layout,
                                                        shapes=self.obstacle_shapes)
            if placed is None:
                continue
            self._slots.place(self.data, placed)
            mujoco.mj_forward(self.model, self.data)
            # The arm must start free: an obstacle may not touch it at q0.
            if self._obstacle_contacts():
                continue
            break
        self._obstacles = placed
        self.model_version += 1
        episode.goal = goal
        episode.extra["start_tcp"] = start
        episode.extra["obstacles"] = [o.as_dict() for o in placed]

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
        """Advance 1 ms with gravity-free joint torques ``tau`` (N m), held over the scene's MuJoCo steps.

        Applied as given after the profile's command latency (the robot side,
        :class:`sim_bridge.robot_side.RobotSide`, validates, clamps and
        rate-limits first)."""
        if self.profile.latency_steps:
            self._pending.append(np.array(tau, dtype=float))
            tau = self._pending.popleft()
        self._tau_applied[:] = tau
        d = self.data
        # The robot compensates gravity with its nominal model at the position it measures.
        d.qfrc_applied[self._dsl] = self._tau_applied + self._robot_model.gravity(self._q_meas)
        np.copyto(self._good_qpos, d.qpos)
        np.copyto(self._good_qvel, d.qvel)
        start = d.time
        try:
            mujoco.mj_step(self.model, d, self._substeps)
        except mujoco.FatalError as error:  # e.g. the arena overflowing after a contact-buffer warning
            fault = self._monitor.engine_error(d, error, start)
        else:
            fault = self._monitor.check(d, start + PHYSICS_DT, start)
        if fault is not None:
            self._recover(fault, start)
        self._measure()

    def _recover(self, fault: PhysicsFault, start: float) -> None:
        """Back to the state before the failed step, at rest, with time going on: never a reset state.

        The first fault of an episode is kept in :attr:`fault` (the episode is over; the bridge
        brakes the arm and reports it); later ones are counted in :attr:`faults`."""
        d = self.data
        if fault.kind == "engine_error":
            # A step stopped by mju_error leaves the data's arena half-used; only a reset frees it.
            # The warning counters survive it: the monitor has counted them already.
            warned = d.warning.number.copy()
            mujoco.mj_resetData(self.model, d)
            d.warning.number[:] = warned
        d.qpos[:] = self._good_qpos
        d.qvel[:] = 0.0
        d.qacc_warmstart[:] = 0.0
        d.mocap_pos[:], d.mocap_quat[:] = self._mocap
        d.time = start + PHYSICS_DT
        try:
            mujoco.mj_forward(self.model, d)
        except mujoco.FatalError:
            pass  # the good state no longer fits the arena either: the next step faults again, braked
        self.faults += 1
        if self.fault is None:
            self.fault = fault

    def _measure(self) -> None:
        if self._noiseless:
            self._q_meas = self.data.qpos[self._qsl].copy()
            self._qd_meas = self.data.qvel[self._dsl].copy()
            return
        noise_q, noise_qd = encoder_noise(self._noise_rng, self.profile, self.limits.n_joints)
        self._q_meas = self.data.qpos[self._qsl] + noise_q
        self._qd_meas = self.data.qvel[self._dsl] + noise_qd
        if self.profile.encoder_resolution > 0.0:
            res = self.profile.encoder_resolution
            self._q_meas = np.round(self._q_meas / res) * res

    # --- state -------------------------------------------------------------------
    @property
    def time(self) -> float:
        return float(self.data.time)

    @property
    def q(self) -> np.ndarray:
        """Joint position the robot reports (rad), with the profile's encoder noise."""
        return self._q_meas.copy()

    @property
    def qd(self) -> np.ndarray:
        """Joint velocity the robot reports (rad/s), with the profile's encoder noise."""
        return self._qd_meas.copy()

    @property
    def q_true(self) -> np.ndarray:
        """Ground-truth joint position (rad), for evaluation only."""
        return self.data.qpos[self._qadr].copy()

    @property
    def qd_true(self) -> np.ndarray:
        """Ground-truth joint velocity (rad/s), for evaluation only."""
        return self.data.qvel[self._dadr].copy()

    @property
    def tau_commanded(self) -> np.ndarray:
        """The gravity-free torque acting in the last step (after the latency queue)."""
        return self._tau_applied.copy()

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

    def box_speed(self) -> float:
        """Linear speed of the box centre (m/s)."""
        if self._box_body < 0:
            raise RuntimeError(f"the {self.task} scene has no box")
        adr = self.model.jnt_dofadr[self.model.body_jntadr[self._box_body]]
        return float(np.linalg.norm(self.data.qvel[adr:adr + 3]))

    def obstacles(self) -> list[dict]:
        """Obstacles of this episode (ground truth): kind ("cuboid", "sphere", "cylinder"),
        position (world, m), quaternion (w, x, y, z), size (MuJoCo half sizes: cuboid
        half-extents, sphere radius, cylinder radius and half-height), rgba,
        bounding_radius. Empty for scenes without obstacles."""
        return [o.as_dict() for o in self._obstacles]

    @property
    def arm_geoms(self) -> frozenset[int]:
        """The geoms of the arm (links, hand, fingers): those whose touch of an obstacle counts."""
        return self._arm_geoms

    def clear_obstacles(self) -> None:
        """Park this episode's obstacles out of reach (the arm's path without them:
        :mod:`policy_node.obstacle.blind`); the next reset samples new ones."""
        if self._slots is None:
            raise RuntimeError(f"the {self.task} scene has no obstacles")
        self._slots.place(self.data, [])
        self._obstacles = []
        self.model_version += 1
        mujoco.mj_forward(self.model, self.data)

    def collides_at(self, qpos: np.ndarray) -> bool:
        """Whether the arm at ``qpos`` (the model's whole qpos) touches an obstacle of this episode;
        leaves the scene's positions at ``qpos`` (kinematics and collision only, no dynamics)."""
        self.data.qpos[:] = qpos
        mujoco.mj_fwdPosition(self.model, self.data)
        return bool(self._obstacle_contacts())

    def _obstacle_contacts(self) -> list[tuple[int, int]]:
        if self._slots is None:
            return []
        active = set(self._slots.active_geoms())
        hits = []
        for i in range(self.data.ncon):
            g1, g2 = int(self.data.contact.geom1[i]), int(self.data.contact.geom2[i])
            if (g1 in active and g2 in self._arm_geoms) or (g2 in active and g1 in self._arm_geoms):
                hits.append((g1, g2))
        return hits

    def in_collision_with_obstacle(self) -> bool:
        """True when any part of the arm (links, hand, fingers) touches an obstacle.

        Reads the contacts MuJoCo found at the start of the last step (or at
        reset), i.e. at most 1 ms old."""
        return bool(self._obstacle_contacts())

    def render(self, width: int = 128, height: int = 128, camera: str = CAMERA) -> np.ndarray:
        """RGB image (height, width, 3) uint8 from the scene camera: the current state (not the
        poses of the live data, which lag one step behind after ``mj_step``)."""
        from sim_bridge.camera import render_state
        if self._renderer is None or (self._renderer.width, self._renderer.height) != (width, height):
            if self._renderer is not None:
                self._renderer.close()
            self._renderer = mujoco.Renderer(self.model, height, width)
            self._render_data = mujoco.MjData(self.model)
        d = self.data
        return render_state(self._renderer, self.model, self._render_data, d.qpos, d.mocap_pos, d.mocap_quat, camera)

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
