"""One configuration object per experiment: thesis-scale defaults (Table A.1) and a reduced CPU preset."""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

# PlaNet's action repeats (Hafner et al. 2019), as SAC-AE uses them. PlaNet has no finger_turn_easy
# and no reacher_hard: they take the repeat of their domain's PlaNet task (finger_spin 2, reacher_easy 4).
ACTION_REPEAT = {
    "cartpole_swingup": 8, "reacher_easy": 4, "reacher_hard": 4, "finger_spin": 2,
    "finger_turn_easy": 2, "ball_in_cup_catch": 4, "cheetah_run": 4, "walker_walk": 2,
}

# sac_ae: the task agent only; cure: the task and the curious agent (Algorithm 1). Table 5.1's two
# pretraining phases use no task reward: random_srl acts uniformly at random and trains the SRL model
# alone; curious_srl lets the curious agent alone act and learn (p_c = 1, no task agent), with the SRL model.
ALGOS = ("sac_ae", "cure", "random_srl", "curious_srl")
SRL_MODELS = ("rae", "curl")


@dataclass(frozen=True)
class CureConfig:
    """Every setting of one run. The defaults are the thesis's (Table A.1, Appendix A.2)."""

    algo: str = "cure"                  # one of ALGOS
    srl: str = "rae"                    # rae (SAC-AE's regularised autoencoder) or curl (InfoNCE)
    task: str = "reacher_easy"          # <domain>_<task> of the DeepMind Control Suite
    seed: int = 0
    # Budget, in environment steps (simulator steps, action repeats counted). The thesis gives no run
    # length ("The total number of episodes depends on the complexity of the task"); 500k is the length of
    # its pretraining runs ("we perform the pretraining for half a million steps").
    total_env_steps: int = 500_000
    # "we pretrain the models with 1000 samples which we collect by rolling out random actions"
    init_random_samples: int = 1000
    eval_every_env_steps: int = 10_000
    eval_episodes: int = 10
    episode_time_limit: float | None = None     # seconds of simulated time; None: the task's own (1000 steps)
    # Observations: 3 stacked RGB frames.
    image_size: int = 84
    frame_stack: int = 3
    camera_id: int = 0
    # Networks (SAC-AE): 4 conv layers 3x3, 32 channels; 50-d features with LayerNorm + tanh.
    num_conv_layers: int = 4
    num_filters: int = 32
    feature_dim: int = 50
    hidden_dim: int = 1024
    # SAC (Table A.1; the rest as SAC-AE's defaults, which §5.3.1 says it follows).
    batch_size: int = 128
    replay_capacity: int = 80_000
    discount: float = 0.99
    critic_lr: float = 1e-3
    critic_beta: float = 0.9            # SAC-AE's Adam beta1 for the critic
    critic_tau: float = 0.01
    # Table A.1 gives only the critic's tau; SAC-AE moves the target encoder faster, at 0.05.
    encoder_tau: float = 0.05
    critic_target_update_freq: int = 2
    actor_lr: float = 1e-3
    actor_beta: float = 0.9
    actor_update_freq: int = 2
    actor_log_std_min: float = -10.0
    actor_log_std_max: float = 2.0
    init_temperature: float = 0.1
    alpha_lr: float = 1e-4
    alpha_beta: float = 0.5             # SAC-AE's Adam beta1 for the temperature
    # SRL model.
    srl_lr: float = 1e-3                # "Autoencoder learning rate"; CURL's encoder and W too
    srl_update_freq: int = 1            # "Decoder update frequency"
    decoder_latent_lambda: float = 1e-6  # SAC-AE's L2 penalty on the latent
    decoder_weight_decay: float = 1e-7   # SAC-AE's decoder weight decay
    curl_crop_pad: int = 4              # pixels of replicate padding before CURL's random crop (84 px)
    # CuRe.
    p_curious: float = 0.2              # "Curious exploration probability p_c"
    # Scale of r_c. The thesis is silent; 1.0 rewards the curious agent with the SRL loss itself,
    # the quantity Eq. 5.2 maximises, and adds no hyperparameter beyond the thesis's.
    curious_reward_scale: float = 1.0
    # Table 5.1: the SHA-256 of the pretrained encoder and SRL model a run starts from ("" : none; set
    # by cure.train --init-srl), so that a run resumes, or a study reuses it, only with the same weights.
    init_srl_sha256: str = ""
    # Bookkeeping.
    checkpoint_every_episodes: int = 5
    device: str = "cpu"

    def __post_init__(self) -> None:
        if self.algo not in ALGOS:
            raise ValueError(f"algo must be one of {ALGOS}, not {self.algo!r}")
        if self.srl not in SRL_MODELS:
            raise ValueError(f"srl must be one of {SRL_MODELS}, not {self.srl!r}")
        if self.task not in ACTION_REPEAT:
            raise ValueError(f"task must be one of {sorted(ACTION_REPEAT)}, not {self.task!r}")
        if not 0.0 <= self.p_curious <= 1.0:
            raise ValueError("p_curious must lie in [0, 1]")
        if self.image_size < 2 * self.num_conv_layers + 5:
            raise ValueError(f"image_size {self.image_size} is too small for {self.num_conv_layers} conv layers")

    @property
    def action_repeat(self) -> int:
        return ACTION_REPEAT[self.task]

    @property
    def domain_and_task(self) -> tuple[str, str]:
        domain, _, task = self.task.partition("_")
        return ("ball_in_cup", "catch") if self.task == "ball_in_cup_catch" else (domain, task)

    @property
    def curious(self) -> bool:
        """A curious agent acts and learns on r_c."""
        return self.algo in ("cure", "curious_srl")

    @property
    def task_agent(self) -> bool:
        """A task agent learns from the task reward (not so in the pretraining algos)."""
        return self.algo in ("sac_ae", "cure")

    def replace(self, **changes: object) -> CureConfig:
        return dataclasses.replace(self, **changes)


THESIS = CureConfig()

# The reduced preset for a 2-core CPU (issue 22 measured ~0.1 s per update here against ~1.5 s at
# the thesis's scale): 48x48 frames, 3 conv layers, hidden 256, batch 64, a smaller replay.
REDUCED = CureConfig(image_size=48, num_conv_layers=3, hidden_dim=256, batch_size=64,
                     replay_capacity=20_000, eval_episodes=5, curl_crop_pad=2)

# A smoke-test preset (the tests, and a check that a command runs end to end in seconds): 16x16
# frames, 2 conv layers, 5-step episodes (0.4 s of reacher), 6 random samples.
TINY = CureConfig(image_size=16, num_conv_layers=2, num_filters=8, hidden_dim=32, batch_size=8,
                  replay_capacity=200, init_random_samples=6, eval_every_env_steps=40, eval_episodes=1,
                  episode_time_limit=0.4, checkpoint_every_episodes=2, curl_crop_pad=1)

PRESETS = {"thesis": THESIS, "reduced": REDUCED, "tiny": TINY}
