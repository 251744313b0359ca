"""One CLAS agent at execution, without ROS: its own π_i, the shared π_c and its own decoder p_θi.

Decentralised execution (thesis §8.3, Fig. 8.3 right): agent i sees only o_i, its own arm's
[q, qd, TCP position (world), TCP quaternion (w x y z, w >= 0)], and o_c, the pot's pose; it
computes v_i = π_i(o_i), v_c = π_c(o_c) (every agent runs its own copy of π_c on the same o_c, so all
copies agree) and a_i = p_θi(o_i, o_c, v_i, v_c), each by its mode (tanh of the mean), as
:meth:`clas.sac.ClasLearner.act` with ``sample=False``. The weights are an export of
:mod:`clas.export`; :class:`ClasAgent` opens exactly three of its files and records which
(:attr:`ClasAgent.loaded_files`).

o_i from a joint state: the TCP pose comes from the arm's own q by forward kinematics (the
project's Pinocchio model of the same URDF, :class:`panda_common.panda_model.PandaKinematics`)
and the arm's mount pose in the world (the scene's ``mount_<i>`` frame); the environment reads
the same pose from MuJoCo (``test/test_clas_agent.py`` checks they agree).
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import torch

from clas.config import LatentModelConfig
from clas.export import CENTRAL_FILE, FORMAT, MANIFEST, agent_decoder_file, agent_policy_file, sha256
from clas.model import AgentDecoder, GaussianHead
from panda_common.panda_limits import N_JOINTS
from panda_common.panda_model import PandaKinematics
from sim_bridge.lift_scene import canonical_quat, compile_lift, mount_pose

CONTROL_HZ = 20  # clas.envs: one action per 50 ms of sim time
QUAT_NORM_TOLERANCE = 1e-3


class AgentError(ValueError):
    """A policy export or an input the agent refuses; the message says which and why."""


def _rotation_to_quat(r: np.ndarray) -> np.ndarray:
    """w x y z of a rotation matrix (Shepperd's method, the branch on the largest diagonal term)."""
    t = np.trace(r)
    if t > 0.0:
        s = math.sqrt(t + 1.0) * 2.0
        q = [0.25 * s, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s]
    elif r[0, 0] > r[1, 1] and r[0, 0] > r[2, 2]:
        s = math.sqrt(1.0 + r[0, 0] - r[1, 1] - r[2, 2]) * 2.0
        q = [(r[2, 1] - r[1, 2]) / s, 0.25 * s, (r[0, 1] + r[1, 0]) / s, (r[0, 2] + r[2, 0]) / s]
    elif r[1, 1] > r[2, 2]:
        s = math.sqrt(1.0 + r[1, 1] - r[0, 0] - r[2, 2]) * 2.0
        q = [(r[0, 2] - r[2, 0]) / s, (r[0, 1] + r[1, 0]) / s, 0.25 * s, (r[1, 2] + r[2, 1]) / s]
    else:
        s = math.sqrt(1.0 + r[2, 2] - r[0, 0] - r[1, 1]) * 2.0
        q = [(r[1, 0] - r[0, 1]) / s, (r[0, 2] + r[2, 0]) / s, (r[1, 2] + r[2, 1]) / s, 0.25 * s]
    q = np.asarray(q)
    return canonical_quat(q / np.linalg.norm(q))


class TcpPose:
    """Arm ``agent``'s TCP pose in the world frame from its joint position, by the Pinocchio model and
    the arm's mount pose in ``scene`` (what an agent computes o_i's pose with)."""

    def __init__(self, scene: str, agent: int) -> None:
        self._kinematics = PandaKinematics()
        self.mount_position, self.mount_rotation = mount_pose(compile_lift(scene, actuation="torque"), agent)

    def __call__(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """TCP position (m) and quaternion (w x y z, w >= 0) at joint position q."""
        p, r = self._kinematics.forward(q)
        return self.mount_position + self.mount_rotation @ p, _rotation_to_quat(self.mount_rotation @ r)


def read_manifest(policy_dir: Path) -> dict:
    path = Path(policy_dir) / MANIFEST
    if not path.is_file():
        raise AgentError(f"{path} does not exist: not a clas.export directory")
    manifest = json.loads(path.read_text())
    if manifest.get("format") != FORMAT:
        raise AgentError(f"{path}: format {manifest.get('format')!r}, expected {FORMAT!r}")
    return manifest


class ClasAgent:
    """Agent ``agent`` of the export in ``policy_dir``: o_i, o_c assembly and its deterministic action."""

    def __init__(self, policy_dir: Path | str, agent: int) -> None:
        self.policy_dir = Path(policy_dir)
        manifest = read_manifest(self.policy_dir)
        config = manifest["config"]
        self.model_config = LatentModelConfig(**config["model"])
        m = self.model_config
        if not (isinstance(agent, int) and 0 <= agent < m.n_agents):
            raise AgentError(f"agent must be an integer in [0, {m.n_agents}) for this {m.n_agents}-agent export, "
                             f"got {agent!r}")
        self.agent = agent
        self.scene = config["scene"]
        self.steps = int(manifest["steps"])
        layers, hidden = int(config["policy_layers"]), m.hidden_dim
        self.policy = GaussianHead(m.agent_obs_dim, m.agent_latent_dim, hidden, layers)
        self.central = GaussianHead(m.central_obs_dim, m.central_latent_dim, hidden, layers)
        self.decoder = AgentDecoder(m)
        self.loaded_files: list[str] = []
        for module, name in ((self.policy, agent_policy_file(agent)), (self.central, CENTRAL_FILE),
                             (self.decoder, agent_decoder_file(agent))):
            module.load_state_dict(self._load(manifest, name))
            module.eval()
        self.tcp_pose = TcpPose(self.scene, agent)

    def _load(self, manifest: dict, name: str) -> dict:
        entry = manifest.get("files", {}).get(name)
        path = self.policy_dir / name
        if entry is None or not path.is_file():
            raise AgentError(f"{self.policy_dir}: no {name} for agent {self.agent}")
        if sha256(path) != entry["sha256"]:
            raise AgentError(f"{path}: sha256 differs from the manifest's (a changed or partly copied export)")
        self.loaded_files.append(name)
        return torch.load(path, map_location="cpu", weights_only=True)

    # -- observations -----------------------------------------------------------------------------------
    def agent_observation(self, q: np.ndarray, qd: np.ndarray, q_pose: np.ndarray | None = None) -> np.ndarray:
        """o_i = [q, qd, TCP position, TCP quaternion] (float32), as :class:`clas.envs.MultiPandaLiftEnv`'s.

        ``q_pose``: the joint position the TCP pose is computed from, default q. The environment reads
        its TCP pose from MuJoCo's body poses after ``mj_step``, which are those of the step's start,
        i.e. of the joint state 1 ms before q; passing that state's q gives exactly its o_i."""
        q = np.asarray(q, dtype=float).reshape(-1)
        qd = np.asarray(qd, dtype=float).reshape(-1)
        q_pose = q if q_pose is None else np.asarray(q_pose, dtype=float).reshape(-1)
        if q.size != N_JOINTS or qd.size != N_JOINTS or q_pose.size != N_JOINTS:
            raise AgentError(f"joint state needs {N_JOINTS} positions and velocities, got {q.size} and {qd.size}")
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd)) and np.all(np.isfinite(q_pose))):
            raise AgentError("joint state not finite")
        position, quat = self.tcp_pose(q_pose)
        return np.concatenate([q, qd, position, quat]).astype(np.float32)

    @staticmethod
    def central_observation(position: np.ndarray, quat: np.ndarray) -> np.ndarray:
        """o_c = [pot position, pot quaternion w x y z with w >= 0] (float32)."""
        position = np.asarray(position, dtype=float).reshape(-1)
        quat = np.asarray(quat, dtype=float).reshape(-1)
        if position.size != 3 or quat.size != 4:
            raise AgentError(f"pot pose needs 3 coordinates and a 4-element quaternion, got {position.size} "
                             f"and {quat.size}")
        if not (np.all(np.isfinite(position)) and np.all(np.isfinite(quat))):
            raise AgentError("pot pose not finite")
        if abs(np.linalg.norm(quat) - 1.0) > QUAT_NORM_TOLERANCE:
            raise AgentError(f"pot orientation is not a unit quaternion (norm {np.linalg.norm(quat):.4f})")
        return np.concatenate([position, canonical_quat(quat)]).astype(np.float32)

    # -- acting -----------------------------------------------------------------------------------------
    def act(self, own_obs: np.ndarray, central_obs: np.ndarray) -> np.ndarray:
        """a_i in [-1, 1]^7 (float32) from o_i and o_c."""
        m = self.model_config
        own = np.asarray(own_obs, dtype=np.float32).reshape(-1)
        central = np.asarray(central_obs, dtype=np.float32).reshape(-1)
        if own.size != m.agent_obs_dim or central.size != m.central_obs_dim:
            raise AgentError(f"o_i must have {m.agent_obs_dim} values and o_c {m.central_obs_dim}, "
                             f"got {own.size} and {central.size}")
        with torch.no_grad():
            o_i, o_c = torch.from_numpy(own)[None], torch.from_numpy(central)[None]
            v_i, v_c = self.policy(o_i).mode, self.central(o_c).mode
            return self.decoder(o_i, o_c, v_i, v_c).mode[0].numpy().astype(np.float32)

    def act_on_state(self, q: np.ndarray, qd: np.ndarray, pot_position: np.ndarray, pot_quat: np.ndarray) -> np.ndarray:
        return self.act(self.agent_observation(q, qd), self.central_observation(pot_position, pot_quat))
