"""Algorithm 1's update: SRL first (its per-sample loss is r_c), then the task and the curious actor-critic."""
from __future__ import annotations

import copy

import numpy as np
import torch

from cure.config import CureConfig
from cure.networks import Encoder, orthogonal_init
from cure.replay import Batch
from cure.sac import SACAgent, soft_update
from cure.srl import CURL, RAE


class Learner:
    """ϕ (shared), its target copy, the SRL model θ, the task agent and, for CuRe, the curious agent.

    Only the SRL optimizer holds θ, so the decoder (or CURL's W) changes by the SRL loss alone; ϕ is
    in the SRL optimizer and in both critics' optimizers (Fig. 5.1: both policies' updates and the SRL
    update change ϕ).
    """

    def __init__(self, config: CureConfig, obs_shape: tuple[int, int, int], action_dim: int) -> None:
        # Small-image updates ran 10-40x slower on this CPU when denormals were not flushed (issue 22).
        torch.set_flush_denormal(True)
        self.config = config
        self.device = torch.device(config.device)
        self.encoder = Encoder(obs_shape, config.num_conv_layers, config.num_filters, config.feature_dim).to(self.device)
        self.encoder.apply(orthogonal_init)
        self.target_encoder = copy.deepcopy(self.encoder)
        if config.srl == "rae":
            self.srl: RAE | CURL = RAE(obs_shape, config.num_conv_layers, config.num_filters, config.feature_dim,
                                       config.decoder_latent_lambda).to(self.device)
            self.srl.apply(orthogonal_init)
            weight_decay = config.decoder_weight_decay
        else:
            self.srl = CURL(config.feature_dim, config.curl_crop_pad).to(self.device)
            weight_decay = 0.0
        self.encoder_optimizer = torch.optim.Adam(self.encoder.parameters(), lr=config.srl_lr)
        self.srl_optimizer = torch.optim.Adam(self.srl.parameters(), lr=config.srl_lr, weight_decay=weight_decay)
        self.task = SACAgent(config, self.encoder, self.target_encoder, action_dim, self.device)
        # The curious agent's critic and temperature: the thesis is silent; they are the task agent's
        # architecture and settings, so that the two agents differ by their reward alone.
        self.curious = (SACAgent(config, self.encoder, self.target_encoder, action_dim, self.device)
                        if config.curious else None)
        self.updates = 0
        # r_c of the last update (scaled), kept for tests and logs.
        self.last_curious_reward: torch.Tensor | None = None

    def srl_loss_per_sample(self, batch: Batch) -> torch.Tensor:
        """The SRL loss of each sample of the batch under the current model, on o_{t+1}.

        r_c is that of o_{t+1}: the state the action led to is what a_t is credited with (the SRL error
        of o_t does not depend on a_t). The SRL model is trained on the same o_{t+1} (SAC-AE
        reconstructs o_t), so that the loss that rewards the curious agent is exactly the loss the SRL
        update minimises.
        """
        return self.srl_loss_per_sample_of(batch.next_obs)

    def srl_loss_per_sample_of(self, obs: torch.Tensor) -> torch.Tensor:
        """The SRL loss of each of the uint8 observations ``obs`` under the current model."""
        return self.srl.per_sample_loss(self.encoder, self.target_encoder, obs)

    def update_srl(self, batch: Batch, step_optimizer: bool = True) -> tuple[torch.Tensor, dict[str, float]]:
        """One SRL step; returns r_c (detached per-sample loss, computed before the step) and metrics."""
        per_sample = self.srl_loss_per_sample(batch)
        loss = per_sample.mean()
        if step_optimizer:
            self.encoder_optimizer.zero_grad()
            self.srl_optimizer.zero_grad()
            loss.backward()
            self.encoder_optimizer.step()
            self.srl_optimizer.step()
        return per_sample.detach(), {"srl_loss": loss.item()}

    def update(self, batch: Batch) -> dict[str, float]:
        c, step = self.config, self.updates
        metrics: dict[str, float] = {}
        if self.curious is not None or step % c.srl_update_freq == 0:
            r_c, m = self.update_srl(batch, step_optimizer=step % c.srl_update_freq == 0)
            metrics.update(m)
        # The pretraining algos use no task reward: their task agent exists but never learns nor acts.
        agents = [("task", self.task, batch.reward)] if c.task_agent else []
        if self.curious is not None:
            r_c = (c.curious_reward_scale * r_c).unsqueeze(1)
            self.last_curious_reward = r_c
            metrics["curious_reward"] = r_c.mean().item()
            agents.append(("curious", self.curious, r_c))
        for name, agent, reward in agents:
            m = agent.update_critic(batch.obs, batch.action, reward, batch.next_obs, batch.not_done)
            if step % c.actor_update_freq == 0:
                m.update(agent.update_actor_and_alpha(batch.obs))
            metrics.update({f"{name}/{k}": v for k, v in m.items()})
        if step % c.critic_target_update_freq == 0:
            for _, agent, _ in agents:
                agent.update_q_target()
            soft_update(self.encoder, self.target_encoder, c.encoder_tau)
        self.updates += 1
        return metrics

    def load_pretrained_srl(self, state: dict) -> None:
        """Table 5.1: start from a pretraining run's encoder ϕ and SRL model θ (``state`` holds their
        ``encoder`` and ``srl`` state dicts). The target encoder starts as a copy of ϕ, as in a fresh
        learner; the optimizers and both agents start fresh."""
        try:
            self.encoder.load_state_dict(state["encoder"])
            self.srl.load_state_dict(state["srl"])
        except (KeyError, RuntimeError) as e:
            raise ValueError("the pretrained SRL weights do not fit this run's encoder and SRL model (same --preset "
                             f"and --srl as the pretraining run?): {e}") from e
        self.target_encoder.load_state_dict(self.encoder.state_dict())

    def srl_state(self) -> dict:
        """What :meth:`load_pretrained_srl` takes: ϕ and θ."""
        return {"encoder": self.encoder.state_dict(), "srl": self.srl.state_dict()}

    def act(self, obs: np.ndarray, curious: bool, sample: bool) -> np.ndarray:
        """The action of the task (or curious) policy for one uint8 observation, as a numpy array."""
        agent = self.curious if curious else self.task
        if agent is None:
            raise ValueError("this learner has no curious agent (algo sac_ae)")
        obs_t = torch.as_tensor(obs, device=self.device).unsqueeze(0)
        return agent.act(obs_t, sample=sample)[0].cpu().numpy()

    def state_dict(self) -> dict:
        return {"encoder": self.encoder.state_dict(), "target_encoder": self.target_encoder.state_dict(),
                "srl": self.srl.state_dict(), "encoder_optimizer": self.encoder_optimizer.state_dict(),
                "srl_optimizer": self.srl_optimizer.state_dict(), "task": self.task.state_dict(),
                "curious": self.curious.state_dict() if self.curious is not None else None,
                "updates": self.updates}

    def load_state_dict(self, state: dict) -> None:
        self.encoder.load_state_dict(state["encoder"])
        self.target_encoder.load_state_dict(state["target_encoder"])
        self.srl.load_state_dict(state["srl"])
        self.encoder_optimizer.load_state_dict(state["encoder_optimizer"])
        self.srl_optimizer.load_state_dict(state["srl_optimizer"])
        self.task.load_state_dict(state["task"])
        if self.curious is not None:
            self.curious.load_state_dict(state["curious"])
        self.updates = int(state["updates"])
