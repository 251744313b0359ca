"""Gymnasium environments ``dual-arm-lift`` and ``four-arm-lift`` (thesis §8.4.1, Appendix B.3.2.1).

N Pandas (:mod:`clas.scene`) hold a pot by its handles, each handle welded to its arm's TCP at reset by
a MuJoCo connect constraint ("position fixed, rotation free"), and have to lift it level.

Action: the joint velocities of every arm, arm-major (arm 0's seven joints first), each in [-1, 1],
scaled by ``velocity_scale`` x the Panda's QD_MAX (:mod:`panda_common.panda_limits`). The default
scale 0.5 is the project's JV default (``controller_node``); the thesis states no velocity limit here.

Rate: the thesis states no control rate for these environments. They were built on robosuite, whose
default ``control_freq`` is 20 Hz with a 2 ms physics step, and those are the values here: one step
holds the action for 25 physics steps (50 ms); a 500-step episode ("we run each episode for 500
steps", B.3.2.1) is 25 s of simulated time.

Observation (partial observability, Fig. 8.3 and §8.4.1: "each agent's observations are the
corresponding robot's joint position and velocity, as well as its end-effector pose"; for lifting "The
shared observation o_c corresponds to the pose of the pot"): a dict with ``arm_<i>`` = o_i =
[q (7), qd (7), TCP position (3, world frame, m), TCP orientation (quaternion w x y z, w >= 0)] and
``pot`` = o_c = [pot position (3), pot quaternion (4, w >= 0)]. The pot's frame is the centre of its
bottom face. :func:`agent_keys` names the keys; :mod:`clas.model` takes exactly this split.

Reward: :func:`lift_reward`, B.1 in the continuous form explained there. Success (``info["is_success"]``,
the thesis defines none for this task; it "enforce[s] success only during high lifts"): the pot above
0.35 m and within 10° of level, i.e. the reward at its per-step maximum of 1.

Episodes end by the time limit only (``truncated`` after ``max_episode_steps``, 500): the welded pot
cannot be dropped. A step at which MuJoCo reports a diverged simulation (bad qacc: it then resets the
data itself) ends the episode as ``terminated`` with ``info["unstable"]``; its reward is 0.

Disturbance (Fig. 8.6, evaluation only): :meth:`MultiPandaLiftEnv.set_disturbance` applies a random force
to the pot's centre of mass during steps 10-100.

Seeding: ``reset(seed=...)`` seeds the episode's initial state, the home posture of every arm plus
uniform noise of ``init_noise`` rad (0.02, robosuite's default initialisation-noise magnitude) per joint.
The weld's TCP-side anchor is then set to where the grip point is, so the constraint holds exactly at
the start (the noise moves the TCPs by up to about 2 cm from the nominal grip points).
"""
from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np

from clas.scene import SCENES, LiftLayout, compile_lift, reset_lift
from panda_common.panda_limits import N_JOINTS, QD_MAX
from sim_bridge.lift_sim import LIFT_HEIGHT, MAX_TILT, lifted

CONTROL_HZ = 20
EPISODE_STEPS = 500
TABLE_TOP_Z = 0.0  # m, sim_bridge/mjcf/lift_common.xml
AGENT_OBS_DIM = 2 * N_JOINTS + 7
CENTRAL_OBS_DIM = 7
AGENT_ACTION_DIM = N_JOINTS
CENTRAL_KEY = "pot"
# Reward B.1's constants: lift offset (m); its saturation height and tilt bound are the success's
# (sim_bridge.lift_sim: LIFT_HEIGHT, MAX_TILT).
LIFT_OFFSET = 0.05
DISTURBANCE_STEPS = (10, 100)  # Fig. 8.6: "during the steps in the interval [10, 100]"


def agent_keys(n_arms: int) -> tuple[str, ...]:
    return tuple(f"arm_{i}" for i in range(n_arms))


def lift_spaces(n_arms: int) -> tuple[gym.spaces.Dict, gym.spaces.Box]:
    """The observation (o_i per arm, o_c) and action (every arm's JV, arm-major) spaces of the lifting task."""
    agent_space = gym.spaces.Box(-np.inf, np.inf, (AGENT_OBS_DIM,), np.float32)
    spaces: dict[str, gym.spaces.Box] = {key: agent_space for key in agent_keys(n_arms)}
    spaces[CENTRAL_KEY] = gym.spaces.Box(-np.inf, np.inf, (CENTRAL_OBS_DIM,), np.float32)
    return gym.spaces.Dict(spaces), gym.spaces.Box(-1.0, 1.0, (n_arms * AGENT_ACTION_DIM,), np.float32)


def checked_action(action: np.ndarray, space: gym.spaces.Box) -> np.ndarray:
    """``action`` as float64 clipped to [-1, 1]; ValueError for another shape or a non-finite value."""
    a = np.asarray(action, dtype=np.float64)
    if a.shape != space.shape:
        raise ValueError(f"action must have shape {space.shape}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError("action contains non-finite values")
    return np.clip(a, -1.0, 1.0)


def lift_reward(height: float, cos_tilt: float) -> float:
    """Reward B.1 of the thesis for a pot ``height`` m above the table, tilted by acos(``cos_tilt``).

    B.1 as the thesis prints it::

        r_lift = max(d - 0.05, 0)
        r_dir  = 1 if cos(α) >= cos(10°) else 0
        r      = 1/3 * { 3 r_dir               for d > 0.35
                       { 10 r_dir + r_lift     for d <= 0.35

    The second branch read with a "+" gives 10/3 per step to a level pot resting on the table, more
    than the lifted pot's 1 and than the stated maximum ("500 steps leading to maximal reward of 500",
    B.3.2.1), and jumps from 3.43 to 1 at d = 0.35. Read as the product 10 r_dir r_lift (a lost
    multiplication sign) it rises from 0 at d = 0.05 to exactly 1 at d = 0.35, meets the first branch
    there and never exceeds 1 per step: the form used here.
    """
    if not (math.isfinite(height) and math.isfinite(cos_tilt)):
        raise ValueError(f"pot height and tilt must be finite, got {height}, {cos_tilt}")
    r_dir = 1.0 if cos_tilt >= math.cos(MAX_TILT) else 0.0
    if height > LIFT_HEIGHT:
        return r_dir
    r_lift = max(height - LIFT_OFFSET, 0.0)
    return 10.0 * r_dir * r_lift / 3.0


def _canonical_quat(q: np.ndarray) -> np.ndarray:
    """q and -q are the same rotation; w >= 0 makes the observation single-valued."""
    return -q if q[0] < 0 else q


class MultiPandaLiftEnv(gym.Env):
    """N Pandas lifting a welded pot; see the module notes for spaces, reward and rates."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": CONTROL_HZ}

    def __init__(self, scene: str = "dual-arm-lift", velocity_scale: float = 0.5,
                 max_episode_steps: int = EPISODE_STEPS, init_noise: float = 0.02,
                 physics_dt: float | None = None, render_mode: str | None = None) -> None:
        if scene not in SCENES:
            raise ValueError(f"unknown scene {scene!r}; expected one of {tuple(SCENES)}")
        if not 0.0 < velocity_scale <= 1.0:
            raise ValueError(f"velocity_scale must be in (0, 1], got {velocity_scale}")
        if max_episode_steps < 1:
            raise ValueError(f"max_episode_steps must be positive, got {max_episode_steps}")
        if physics_dt is not None and not (0.0 < physics_dt <= 0.01
                                           and abs(round(1.0 / (CONTROL_HZ * physics_dt)) * physics_dt * CONTROL_HZ - 1) < 1e-9):
            raise ValueError(f"physics_dt must divide the {1000 // CONTROL_HZ} ms control period, got {physics_dt}")
        if init_noise < 0.0:
            raise ValueError(f"init_noise must be >= 0, got {init_noise}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.scene = scene
        self.n_arms = SCENES[scene][1]
        self.velocity_scale = float(velocity_scale)
        self.max_episode_steps = int(max_episode_steps)
        self.init_noise = float(init_noise)
        self.disturbance: tuple[float, float] | None = None
        self.render_mode = render_mode
        self.model = compile_lift(scene)
        self.data = mujoco.MjData(self.model)
        self.layout = LiftLayout(self.model, self.n_arms)
        if physics_dt is not None:
            # 1 ms keeps MuJoCo's solution bounded under Fig. 8.6's 200-250 N on the 1 kg pot with saturated
            # joint commands, where 2 ms diverged in 4 of 10 probes (docs/clas.md); it doubles the step cost.
            self.model.opt.timestep = float(physics_dt)
        self.substeps = round(1.0 / (CONTROL_HZ * self.model.opt.timestep))
        self._qd_max = np.tile(QD_MAX * self.velocity_scale, self.n_arms)
        self._actuators = self.layout.actuators.reshape(-1)
        self.keys = agent_keys(self.n_arms)
        self.observation_space, self.action_space = lift_spaces(self.n_arms)
        self._steps = 0
        self._renderer: mujoco.Renderer | None = None

    # -- state --------------------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        super().reset(seed=seed)
        # The one reset of the scene, shared with the sim bridge's (sim_bridge.lift_sim): same seed, same state.
        reset_lift(self.model, self.data, self.layout, self.np_random, self.init_noise)
        self._steps = 0
        return self._observation(), self._info(unstable=False)

    def step(self, action: np.ndarray) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        a = checked_action(action, self.action_space)
        d = self.data
        d.ctrl[self._actuators] = a * self._qd_max
        d.xfrc_applied[self.layout.pot, :3] = self._disturbance_force()
        diverged_before = d.warning[mujoco.mjtWarning.mjWARN_BADQACC].number
        mujoco.mj_step(self.model, d, nstep=self.substeps)
        self._steps += 1
        unstable = d.warning[mujoco.mjtWarning.mjWARN_BADQACC].number > diverged_before
        height, cos_tilt = self.pot_height(), self.pot_cos_tilt()
        reward = 0.0 if unstable else lift_reward(height, cos_tilt)
        truncated = self._steps >= self.max_episode_steps
        return self._observation(), reward, unstable, truncated, self._info(unstable)

    # -- the disturbance test of Fig. 8.6 --------------------------------------------------------------
    def set_disturbance(self, force_range: tuple[float, float] | None) -> None:
        """Fig. 8.6: "Force is applied during the steps in the interval [10, 100], and force vector values are
        uniformly sampled at each step to be in a certain range". The thesis gives neither the unit nor how
        a vector is drawn from a scalar range; here, at every step k with 10 <= k <= 100 (0-based), a force
        in newtons of magnitude U(low, high) in a uniformly random direction acts on the pot's centre of
        mass, drawn from the episode's seeded generator. ``None`` turns it off."""
        if force_range is not None:
            low, high = (float(x) for x in force_range)
            if not (0.0 <= low <= high and math.isfinite(high)):
                raise ValueError(f"force range must satisfy 0 <= low <= high < inf, got {force_range}")
            force_range = (low, high)
        self.disturbance = force_range

    def _disturbance_force(self) -> np.ndarray:
        if self.disturbance is None or not DISTURBANCE_STEPS[0] <= self._steps <= DISTURBANCE_STEPS[1]:
            return np.zeros(3)
        direction = self.np_random.normal(size=3)
        direction /= np.linalg.norm(direction)
        return self.np_random.uniform(*self.disturbance) * direction

    # -- quantities ---------------------------------------------------------------------------------
    def pot_height(self) -> float:
        """d of B.1: height of the pot's bottom centre above the table top (m)."""
        return float(self.data.xpos[self.layout.pot][2] - TABLE_TOP_Z)

    def pot_cos_tilt(self) -> float:
        """cos of the angle between the pot's up axis and the world's."""
        return float(self.data.xmat[self.layout.pot][8])

    def weld_errors(self) -> np.ndarray:
        """Per arm, the distance (m) between the pot's grip point and the point of the TCP welded to it."""
        d, lay = self.data, self.layout
        out = np.empty(self.n_arms)
        for i, eq in enumerate(lay.welds):
            grip = d.xpos[lay.pot] + d.xmat[lay.pot].reshape(3, 3) @ self.model.eq_data[eq, 0:3]
            held = d.xpos[lay.tcp[i]] + d.xmat[lay.tcp[i]].reshape(3, 3) @ self.model.eq_data[eq, 3:6]
            out[i] = np.linalg.norm(grip - held)
        return out

    def _observation(self) -> dict[str, np.ndarray]:
        d, lay = self.data, self.layout
        obs = {}
        for i, key in enumerate(self.keys):
            tcp = lay.tcp[i]
            obs[key] = np.concatenate([d.qpos[lay.qpos[i]], d.qvel[lay.dof[i]], d.xpos[tcp],
                                       _canonical_quat(d.xquat[tcp])]).astype(np.float32)
        obs[CENTRAL_KEY] = np.concatenate([d.xpos[lay.pot], _canonical_quat(d.xquat[lay.pot])]).astype(np.float32)
        return obs

    def _info(self, unstable: bool) -> dict[str, Any]:
        height, cos_tilt = self.pot_height(), self.pot_cos_tilt()
        # After a divergence MuJoCo has reset the state to qpos0 mid-step: nothing in it is a success.
        return {"pot_height": height, "pot_cos_tilt": cos_tilt, "unstable": unstable,
                "is_success": bool(not unstable and lifted(height, cos_tilt))}

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array":
            return None
        if self._renderer is None:
            self._renderer = mujoco.Renderer(self.model, 480, 640)
        self._renderer.update_scene(self.data)
        return self._renderer.render()

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


def make_env(name: str, **kwargs: Any) -> MultiPandaLiftEnv:
    """``dual-arm-lift`` or ``four-arm-lift`` with the given keyword arguments."""
    return MultiPandaLiftEnv(scene=name, **kwargs)
