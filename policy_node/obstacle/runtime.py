"""The policy node's core for the chapter-7 obstacle policy (TD3 in the RMP space, seen through the beta-VAE).

Inputs as for :class:`policy_node.runtime.PolicyRuntime` (joint state, goal) plus the latent
mean of the latest camera image (``/perception/latent`` from the ``vae_encoder`` node). The
observation is :func:`panda_common.tasks.obstacle_observation.obstacle_observation`, the function
the training environment uses. The policy's ``manifest.json`` says what it needs from the rest
of the graph (:func:`deployment_requirements`): the RMP goal attractor on for residual learning
(RPL) and off for vanilla learning (VL), the RMP gains and action scale it was trained with,
and the very encoder weights it was trained with.
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from controller_node.spaces import RMP_SPACE
from panda_common.paths import data_path
from panda_common.tasks.obstacle_observation import obstacle_observation, observation_dim
from policy_node.runtime import PolicyRuntime

# The thesis's method, residual policy learning over the RMP baseline (RPL: 90 % of held-out
# episodes, no collision; the shipped VL policy: 80 %; docs/results.md).
DEFAULT_POLICY = data_path("policy_node", "obstacle", "policies", "RPL", "model.zip")


@dataclass(frozen=True)
class ObstacleRuntimeConfig:
    policy_path: str = str(DEFAULT_POLICY)
    joint_state_timeout: float = 0.1  # s
    latent_timeout: float = 0.25  # s (the camera and the encoder run at 30 Hz)
    goal_timeout: float = 0.0  # s; 0: a goal never goes stale

    def validated(self) -> ObstacleRuntimeConfig:
        for name in ("joint_state_timeout", "latent_timeout"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)}")
        if self.goal_timeout < 0:
            raise ValueError(f"goal_timeout must be >= 0, got {self.goal_timeout}")
        if not Path(self.policy_path).is_file():
            raise FileNotFoundError(f"policy_path {self.policy_path!r} does not exist")
        return self


def read_manifest(policy_path: Path) -> dict:
    path = Path(policy_path).with_name("manifest.json")
    if not path.is_file():
        raise FileNotFoundError(f"{path} missing: an obstacle policy ships with its manifest.json")
    manifest = json.loads(path.read_text())
    if manifest.get("action_space") != RMP_SPACE or manifest.get("mode") not in ("RPL", "VL"):
        raise ValueError(f"{path}: not an obstacle policy (action space {manifest.get('action_space')!r}, "
                         f"mode {manifest.get('mode')!r}; expected RMP and RPL or VL)")
    return manifest


def deployment_requirements(policy_path: Path) -> dict:
    """What the graph must run for this policy: ``{"controller": {...}, "vae_encoder": {...}}``."""
    manifest = read_manifest(policy_path)
    encoder = Path(policy_path).with_name(manifest["encoder"]["weights"])
    controller = {"action_space": RMP_SPACE, "rmp_baseline": manifest["mode"] == "RPL"}
    controller.update(manifest.get("controller", {}))
    return {"controller": controller,
            "vae_encoder": {"weights_path": str(encoder)}}


class ObstacleRuntime(PolicyRuntime):
    def __init__(self, config: ObstacleRuntimeConfig) -> None:  # noqa: D107 (no PPO: TD3)
        self.config = config = config.validated()
        self.info = manifest = read_manifest(Path(config.policy_path))
        self.latent_dim = int(manifest["env"]["latent_dim"])
        if int(manifest["env"]["observation_dim"]) != observation_dim(self.latent_dim):
            raise ValueError(f"policy observes {manifest['env']['observation_dim']} values, the obstacle "
                             f"observation builds {observation_dim(self.latent_dim)}")
        import torch

        from stable_baselines3 import TD3

        from panda_common.panda_model import PandaKinematics

        torch.set_num_threads(1)
        # A shipped zip is SB3's plain TD3 (policy_node.obstacle.store.save_plain).
        self.model = TD3.load(config.policy_path, device="cpu")
        if self.model.observation_space.shape != (observation_dim(self.latent_dim),):
            raise ValueError(f"policy network takes {self.model.observation_space.shape}")
        self.kinematics = PandaKinematics()
        self.q = self.qd = self.goal = None
        self.latent: np.ndarray | None = None

        self.t_joint = self.t_goal = self.t_latent = None

    @property
    def needs_object(self) -> bool:
        return False

    def set_latent(self, mean: np.ndarray, now: float) -> None:
        mean = np.asarray(mean, dtype=float).reshape(-1)
        if mean.size != self.latent_dim or not np.all(np.isfinite(mean)):
            raise ValueError(f"latent needs {self.latent_dim} finite values, got {mean.size}")
        self.latent, self.t_latent = mean, now

    def missing_or_stale(self, now: float) -> str | None:
        reason = super().missing_or_stale(now)
        if reason is not None:
            return reason
        if self.t_latent is None:
            return "no latent received yet"
        if now - self.t_latent > self.config.latent_timeout:
            return (f"latent stale ({now - self.t_latent:.3f} s old, "
                    f"timeout {self.config.latent_timeout:.3f} s)")
        return None

    def observation(self) -> np.ndarray:
        return obstacle_observation(self.kinematics, self.q, self.qd, self.latent, self.goal)
