"""A policy-level latency: each action applied a fixed number of policy steps after it was decided.

Shared by the ROS-free evaluation (``policy_eval --action-delay``) and the policy node (its
``action_delay`` parameter), so that a delayed graph episode and a delayed ROS-free one are the same rule.
"""
from __future__ import annotations

from collections import deque

import numpy as np


class ActionDelay:
    """Call with the action decided now; returns the one to apply now, decided ``steps`` calls earlier.

    Until the first decision is ``steps`` old, the first one is applied, as if it had come at once: every
    action space then starts as undelayed, where "hold still" would be a different action in each."""

    def __init__(self, steps: int) -> None:
        if int(steps) != steps or steps < 0:
            raise ValueError(f"action delay must be a whole number >= 0 of policy steps, got {steps}")
        self.steps = int(steps)
        self._decided: deque[np.ndarray] = deque()

    def __call__(self, action: np.ndarray) -> np.ndarray:
        self._decided.append(np.array(action, copy=True))
        if len(self._decided) > self.steps + 1:
            self._decided.popleft()
        return self._decided[0]

    def reset(self) -> None:
        """A new episode (or a restart after silence): nothing decided yet."""
        self._decided.clear()
