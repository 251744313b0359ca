"""Settings of the CLAS latent action model, with the thesis's values where it gives them (§8.3) and the
reason for each choice where it is silent."""
from __future__ import annotations

from dataclasses import dataclass

from clas.envs import AGENT_ACTION_DIM, AGENT_OBS_DIM, CENTRAL_OBS_DIM


@dataclass(frozen=True)
class LatentModelConfig:
    """Sizes of the latent action model q_φ(v | o, a), p_θi(a_i | o_i, o_c, v_i, v_c), p_ψ(v | o)."""

    n_agents: int = 2
    agent_obs_dim: int = AGENT_OBS_DIM      # o_i: q, qd, TCP pose (clas.envs)
    central_obs_dim: int = CENTRAL_OBS_DIM  # o_c: the pot's pose
    agent_action_dim: int = AGENT_ACTION_DIM
    # Latent sizes: the thesis gives none. v_c: 6, the wrench on the object that §8.3 and Fig. 8.1 name
    # as the ideal central action ("controlling the wrench applied to the object only requires an
    # action space with six dimensions"). v_i: 2 per agent, the 7-joint arm's one redundant degree of
    # freedom about a 6-D task plus one spare; v_i + v_c = 8 per decoder, about the arm's 7 joints.
    agent_latent_dim: int = 2
    central_latent_dim: int = 6
    # "Encoders and decoders have three hidden layers"; "Actor, critic, and prior networks have two
    # hidden layers" (§8.3). Widths: not given; 256, the width of SAC's networks (Haarnoja et al. 2018),
    # for every network.
    encoder_layers: int = 3
    decoder_layers: int = 3
    prior_layers: int = 2
    hidden_dim: int = 256
    # Adam ("For training, we use the Adam optimizer"); the rate is not given: 3e-4, SAC's.
    lr: float = 3e-4
    # Weight of the KL term: 1, Eq. 8.1 as derived (no β).
    kl_weight: float = 1.0

    def __post_init__(self) -> None:
        for name in ("n_agents", "agent_obs_dim", "central_obs_dim", "agent_action_dim", "agent_latent_dim",
                     "central_latent_dim", "encoder_layers", "decoder_layers", "prior_layers", "hidden_dim"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if self.lr <= 0.0 or self.kl_weight < 0.0:
            raise ValueError(f"lr must be > 0 and kl_weight >= 0, got {self.lr}, {self.kl_weight}")

    @property
    def latent_dim(self) -> int:
        """dim v = N dim v_i + dim v_c."""
        return self.n_agents * self.agent_latent_dim + self.central_latent_dim

    @property
    def joint_obs_dim(self) -> int:
        """dim o = N dim o_i + dim o_c."""
        return self.n_agents * self.agent_obs_dim + self.central_obs_dim


# clas; laser, a single agent in a learned latent action space (§8.4.2, clas.laser); and the raw-action SAC
# baselines single, full_dec, shared_q (clas.baselines).
METHODS = ("clas", "laser", "single", "full_dec", "shared_q")
CONTROLS = ("actuators", "controller")


@dataclass(frozen=True)
class ClasConfig:
    """One CLAS training run: the latent model, SAC on the latent policies, the schedule."""

    scene: str = "dual-arm-lift"
    seed: int = 0
    # clas, or one of the thesis's baselines (§8.4.2): laser (clas.laser), single, full_dec, shared_q
    # (clas.baselines).
    method: str = "clas"
    model: LatentModelConfig = LatentModelConfig()
    # Budget in environment steps. The thesis's text gives no run length for Fig. 8.5.
    total_steps: int = 1_000_000
    # "At the beginning of training, we only update the latent action model using random actions in a
    # warm-up phase that lasts for a hundred thousand steps."
    warmup_steps: int = 100_000
    # SAC (Haarnoja et al. 2018, the thesis's [64]; values not in the thesis): batch 256, γ 0.99,
    # τ 0.005, Adam 3e-4 for actor, critic and temperature, target entropy -dim(v), one update per step.
    batch_size: int = 256
    replay_capacity: int = 1_000_000
    discount: float = 0.99
    tau: float = 0.005
    actor_lr: float = 3e-4
    critic_lr: float = 3e-4
    alpha_lr: float = 3e-4
    init_temperature: float = 1.0
    # "Actor, critic, and prior networks have two hidden layers"; width as the latent model's.
    policy_layers: int = 2
    critic_layers: int = 2
    # Bookkeeping: evaluation (deterministic policies, fixed seeds) and checkpoints, at episode ends.
    eval_every_steps: int = 10_000
    eval_episodes: int = 5
    checkpoint_every_episodes: int = 5
    max_episode_steps: int = 500
    # MuJoCo step (s): None keeps the scene's 2 ms (robosuite's default); 0.001 matches the graph's 1 kHz
    # bridge and keeps Fig. 8.6's disturbance bounded (docs/clas.md).
    physics_dt: float | None = None
    # What turns the actions into joint torques: "actuators", MuJoCo's velocity actuators (the thesis's
    # robosuite joint-velocity control); "controller", the deployment's 1 kHz JV controllers with their
    # safety layer and the bridge's robot sides (clas.deployed_env), what the graph runs; 1 ms physics.
    control: str = "actuators"

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ValueError(f"method must be one of {METHODS}, got {self.method!r}")
        if self.model.n_agents != {"dual-arm-lift": 2, "four-arm-lift": 4}.get(self.scene):
            raise ValueError(f"scene {self.scene!r} does not have {self.model.n_agents} arms")
        for name in ("total_steps", "batch_size", "replay_capacity", "eval_every_steps", "eval_episodes",
                     "checkpoint_every_episodes", "max_episode_steps", "policy_layers", "critic_layers"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if not 0 <= self.warmup_steps <= self.total_steps:
            raise ValueError(f"warmup_steps must be in [0, total_steps], got {self.warmup_steps}")
        if self.physics_dt is not None and not 0.0 < self.physics_dt <= 0.01:
            raise ValueError(f"physics_dt must be in (0, 0.01] s, got {self.physics_dt}")
        if self.control not in CONTROLS:
            raise ValueError(f"control must be one of {CONTROLS}, got {self.control!r}")
        if self.control == "controller" and self.physics_dt not in (None, 0.001):
            raise ValueError(f"control 'controller' steps the bridge's 1 ms physics; physics_dt {self.physics_dt} s")
        if not (0.0 < self.discount < 1.0 and 0.0 < self.tau <= 1.0):
            raise ValueError(f"discount must be in (0, 1) and tau in (0, 1], got {self.discount}, {self.tau}")


def scene_config(scene: str, **changes: object) -> ClasConfig:
    """The thesis-scale configuration for ``scene`` (its number of agents), with ``changes`` applied."""
    n_agents = {"dual-arm-lift": 2, "four-arm-lift": 4}.get(scene)
    if n_agents is None:
        raise ValueError(f"unknown scene {scene!r}")
    model = changes.pop("model", LatentModelConfig(n_agents=n_agents))
    return ClasConfig(scene=scene, model=model, **changes)  # type: ignore[arg-type]


# A smoke-scale preset for a shared 2-core CPU: minutes, not the thesis's budget. 2,000 warm-up steps
# (4 episodes) instead of 100,000, batch 128, hidden 128.
SMOKE_CHANGES: dict[str, object] = {"total_steps": 10_000, "warmup_steps": 2_000, "batch_size": 128,
                                    "replay_capacity": 50_000, "eval_every_steps": 2_500, "eval_episodes": 2,
                                    "checkpoint_every_episodes": 2}
SMOKE_HIDDEN = 128
