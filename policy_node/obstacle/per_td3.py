"""TD3 with proportional prioritized experience replay (Schaul et al. 2016; thesis section 7.2.2).

Stable-Baselines3 has no prioritized replay, so this adds it: transitions are drawn with
probability p_i^alpha / sum_k p_k^alpha, p_i = |TD error| + eps (new transitions get the
largest priority so far), and the critic loss is weighted by the importance weights
(N P(i))^-beta / max_j (N P(j))^-beta, beta annealed from beta0 to 1 over training.
Sampling is a cumulative sum and a binary search, O(N) per batch; cheap at the buffer sizes
reached here. Only a single (non-vectorised) environment is supported. The TD error of a
transition is the mean over the twin critics of |Q_i - target|. Transitions may be n-step
(``n_steps``, SB3's ``NStepReplayBuffer``), the target then discounted by gamma^n.
``actor_learning_rate`` lets the actor learn slower than the critic, as DDPG does (1e-4 against
1e-3); ``actor_starts`` holds the actor until the critic has burnt in (the target networks
follow as usual).
"""
from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import torch as th
from stable_baselines3 import TD3
from stable_baselines3.common.buffers import NStepReplayBuffer
from stable_baselines3.common.utils import polyak_update

if TYPE_CHECKING:
    from stable_baselines3.common.noise import ActionNoise
    from stable_baselines3.common.type_aliases import ReplayBufferSamples
    from stable_baselines3.common.vec_env import VecNormalize


class PrioritizedReplayBuffer(NStepReplayBuffer):
    """Prioritized replay of n-step transitions (SB3's ``NStepReplayBuffer``: ``n_steps`` = 1 is
    the one-step buffer; the n-step return stops at a termination or a time-out)."""

    def __init__(self, *args, alpha: float = 0.6, beta0: float = 0.4, eps: float = 1e-3, n_steps: int = 1,
                 gamma: float = 0.99, **kwargs) -> None:
        if int(n_steps) < 1:
            raise ValueError(f"n_steps must be >= 1, got {n_steps}")
        super().__init__(*args, n_steps=int(n_steps), gamma=float(gamma), **kwargs)
        if self.n_envs != 1:
            raise ValueError("PrioritizedReplayBuffer supports one environment")
        self.alpha, self.beta, self.eps = float(alpha), float(beta0), float(eps)
        self.priorities = np.zeros(self.buffer_size)
        self.max_priority = 1.0
        self.last_indices: np.ndarray | None = None
        self.last_weights: th.Tensor | None = None

    def add(self, *args, **kwargs) -> None:
        self.priorities[self.pos] = self.max_priority
        super().add(*args, **kwargs)

    def sample(self, batch_size: int, env: VecNormalize | None = None) -> ReplayBufferSamples:
        n = self.buffer_size if self.full else self.pos
        p = self.priorities[:n] ** self.alpha
        cdf = np.cumsum(p)
        idx = np.searchsorted(cdf, np.random.uniform(0.0, cdf[-1], size=batch_size), side="right")
        idx = np.minimum(idx, n - 1)
        probs = p[idx] / cdf[-1]
        weights = (n * probs) ** -self.beta
        weights /= weights.max()
        self.last_indices = idx
        self.last_weights = th.as_tensor(weights, dtype=th.float32, device=self.device).reshape(-1, 1)
        return self._get_samples(idx, env=env)

    def update_priorities(self, indices: np.ndarray, td_errors: np.ndarray) -> None:
        pr = np.abs(td_errors) + self.eps
        self.priorities[indices] = pr
        self.max_priority = max(self.max_priority, float(pr.max()))


class PERTD3(TD3):
    """SB3's TD3 whose critic loss is importance-weighted and which updates the priorities."""

    def __init__(self, *args, beta0: float = 0.4, beta_steps: int = 100_000,
                 actor_learning_rate: float | None = None, actor_starts: int = 0, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.beta0, self.beta_steps = float(beta0), int(beta_steps)
        # None: the critic's learning rate (SB3's TD3); else a constant actor rate (DDPG's 1e-4 / 1e-3).
        self.actor_learning_rate = actor_learning_rate
        # Critic burn-in (residual policy learning, Silver et al. 2018): the actor stays as it
        # started until this many env steps, while the critic learns the value of its behaviour.
        self.actor_starts = int(actor_starts)

    def _sample_action(self, learning_starts: int, action_noise: ActionNoise | None = None, n_envs: int = 1):
        # Noise with an ``explore`` method (exploration.HeldRandomActionNoise) sees the actor's action:
        # ez-greedy replaces it while a held random action lasts, which additive noise cannot.
        explore = getattr(action_noise, "explore", None)
        if explore is None or self.num_timesteps < learning_starts:
            return super()._sample_action(learning_starts, action_noise, n_envs)
        _, scaled = super()._sample_action(learning_starts, None, n_envs)
        scaled = np.stack([explore(a) for a in scaled])
        return self.policy.unscale_action(scaled), scaled

    @th.no_grad()
    def critic_target_values(self, data: ReplayBufferSamples) -> th.Tensor:
        """TD3's clipped double-Q target of a batch: its (n-step) return plus, unless the episode
        terminated within it, the discounted twin minimum at the smoothed target action. The
        discount is gamma^k for a k-step transition (``data.discounts``), gamma without them."""
        noise = data.actions.clone().data.normal_(0, self.target_policy_noise)
        noise = noise.clamp(-self.target_noise_clip, self.target_noise_clip)
        next_actions = (self.actor_target(data.next_observations) + noise).clamp(-1, 1)
        next_q = th.cat(self.critic_target(data.next_observations, next_actions), dim=1)
        next_q, _ = th.min(next_q, dim=1, keepdim=True)
        discounts = data.discounts if data.discounts is not None else self.gamma
        return data.rewards + (1 - data.dones) * discounts * next_q

    def train(self, gradient_steps: int, batch_size: int = 100) -> None:
        self.policy.set_training_mode(True)
        actor_lr = getattr(self, "actor_learning_rate", None)  # absent in models saved before it existed
        self._update_learning_rate([self.critic.optimizer] if actor_lr else [self.actor.optimizer, self.critic.optimizer])
        if actor_lr:
            for group in self.actor.optimizer.param_groups:
                group["lr"] = actor_lr
        buffer: PrioritizedReplayBuffer = self.replay_buffer  # type: ignore[assignment]
        buffer.beta = min(1.0, self.beta0 + (1.0 - self.beta0) * self.num_timesteps / max(1, self.beta_steps))
        actor_losses, critic_losses = [], []
        for _ in range(gradient_steps):
            self._n_updates += 1
            data = buffer.sample(batch_size, env=self._vec_normalize_env)
            weights = buffer.last_weights
            target_q = self.critic_target_values(data)
            current_q = self.critic(data.observations, data.actions)
            critic_loss = sum((weights * (q - target_q) ** 2).mean() for q in current_q)
            critic_losses.append(critic_loss.item())
            self.critic.optimizer.zero_grad()
            critic_loss.backward()
            self.critic.optimizer.step()
            with th.no_grad():
                td = th.cat([(q - target_q).abs() for q in current_q], dim=1).mean(dim=1)
            buffer.update_priorities(buffer.last_indices, td.cpu().numpy())
            if self._n_updates % self.policy_delay == 0:
                if self.num_timesteps >= getattr(self, "actor_starts", 0):
                    actor_loss = -self.critic.q1_forward(data.observations, self.actor(data.observations)).mean()
                    actor_losses.append(actor_loss.item())
                    self.actor.optimizer.zero_grad()
                    actor_loss.backward()
                    self.actor.optimizer.step()
                polyak_update(self.critic.parameters(), self.critic_target.parameters(), self.tau)
                polyak_update(self.actor.parameters(), self.actor_target.parameters(), self.tau)
                polyak_update(self.critic_batch_norm_stats, self.critic_batch_norm_stats_target, 1.0)
                polyak_update(self.actor_batch_norm_stats, self.actor_batch_norm_stats_target, 1.0)
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        if actor_losses:
            self.logger.record("train/actor_loss", np.mean(actor_losses))
        self.logger.record("train/critic_loss", np.mean(critic_losses))
        self.logger.record("train/per_beta", buffer.beta)
