"""Exploration noise of the obstacle training: Gaussian plus temporally extended random actions.

Table B.1's Gaussian noise is white: independent every 60 Hz step, it averages out within the
0.3-0.7 s before the baseline meets the obstacle, and the detours that pass one are sustained
displacements. Measured on 60 episodes of the RMP baseline with no policy: white noise (sigma
0.2) or Ornstein-Uhlenbeck noise (sigma 0.3, 0.6) reached the goal in none, while a uniform
random action held for the first 20-45 steps and then released reached it in 5-8 %.
So, as in temporally extended epsilon-greedy (Dabney et al. 2021, "ez-greedy"), an episode
starts with probability ``start_prob`` with a random action u ~ U(-1, 1)^7 held for n ~ U{n_min..n_max}
steps, and any later step starts one with probability ``step_prob``; the Gaussian part
(sigma scheduled by the training callback) is added throughout. The action is clipped to
[-1, 1].

By default u is an offset added to the actor's action. ``replace`` (ez-greedy itself,
:meth:`HeldRandomActionNoise.explore`) makes u the action while it is held, whatever the actor
says (in RPL: the baseline plus a random residual, the 5-8 % above), since an offset does nothing
along a joint the actor holds at +-1. Measured on seed 0 at 200 k steps: VL 65 % of held-out
episodes with the offset, 0 % with replacement; RPL 0 % with either (one seed each), with
one-step TD3 targets. ``release`` fades a held action out linearly (over ``release`` times its
held length) instead of stopping it at once: on the baseline alone it raised the share of held
episodes that reach the goal from 3 % to 10 % (40 each), but RPL with 20-step returns and it had
no validation success by 70 k steps (stopped), against 60 % at 50 k without it (seed 0).
"""
from __future__ import annotations

import numpy as np
from stable_baselines3.common.noise import ActionNoise


class HeldRandomActionNoise(ActionNoise):
    def __init__(self, dim: int, sigma: float, start_prob: float = 0.5, step_prob: float = 0.01,
                 steps: tuple[int, int] = (15, 60), seed: int | None = None, replace: bool = False,
                 release: float = 0.0) -> None:
        super().__init__()
        if not (0 <= start_prob <= 1 and 0 <= step_prob <= 1 and 1 <= steps[0] <= steps[1] and sigma >= 0
                and 0 <= release <= 10):
            raise ValueError(f"bad held-action noise settings: start_prob {start_prob}, step_prob {step_prob}, "
                             f"steps {steps}, sigma {sigma}, release {release}")
        self.dim, self.sigma = int(dim), float(sigma)
        self.replace = bool(replace)
        self.release = float(release)
        self._ramp = 0  # release steps of the current held action
        self.start_prob, self.step_prob, self.steps = float(start_prob), float(step_prob), (int(steps[0]), int(steps[1]))
        self.rng = np.random.default_rng(seed)
        self.offset = np.zeros(self.dim)
        self.left = 0  # steps the current offset still lasts
        self._episode_start = True

    def _maybe_start(self, prob: float) -> None:
        if self.left == 0 and self.rng.uniform() < prob:
            self.offset = self.rng.uniform(-1.0, 1.0, self.dim)
            hold = int(self.rng.integers(self.steps[0], self.steps[1] + 1))
            self._ramp = int(round(self.release * hold))
            self.left = hold + self._ramp

    def _next(self) -> tuple[float, np.ndarray]:
        """(weight of the held action this step: 1 while held, falling linearly to 0 over the release,
        0 when none; the held action times its weight plus Gaussian noise)."""
        self._maybe_start(self.start_prob if self._episode_start else self.step_prob)
        self._episode_start = False
        weight = 0.0 if self.left == 0 else min(1.0, self.left / (self._ramp + 1))
        self.left = max(0, self.left - 1)
        return weight, weight * self.offset + self.sigma * self.rng.normal(size=self.dim)

    def __call__(self) -> np.ndarray:
        """The additive form: the held offset plus Gaussian noise."""
        return self._next()[1].astype(np.float32)

    def explore(self, action: np.ndarray) -> np.ndarray:
        """The actor's ``action`` (in [-1, 1]) made exploratory: while a held action lasts it replaces
        ``action`` (``replace``; during a release the two are blended) or is added to it; Gaussian
        noise on top; clipped to [-1, 1]."""
        weight, noise = self._next()
        base = (1.0 - weight) * action if self.replace else action
        return np.clip(base + noise, -1.0, 1.0).astype(np.float32)

    def reset(self) -> None:
        self.left = self._ramp = 0
        self._episode_start = True

    def __repr__(self) -> str:
        return (f"HeldRandomActionNoise(sigma={self.sigma}, start_prob={self.start_prob}, "
                f"step_prob={self.step_prob}, steps={self.steps}, replace={self.replace}, release={self.release})")
