"""How well the JP space tracks its targets when the policy's actions jitter from step to step (issue #26).

    ./run.sh bench bench_jp_tracking

The reach env (240 Hz control, 60 Hz policy, nominal profile, episode seed 13) is driven for 200 policy
steps by a = 0.3 sin(2 pi k / 120) + sigma N(0, 1) on every joint (clipped to [-1, 1]), for the
jitter levels sigma below; PPO's initial exploration is sigma = exp(-1) = 0.37 (policy_node.training).
Prints, per sigma, the mean over steps of the mean |q - s(a)| over the joints (rad) and the largest joint
speed (rad/s). A figure, not a timing: the numbers do not depend on the machine.
"""
from __future__ import annotations

import numpy as np

from policy_node.envs import PandaEnv

SIGMAS = (0.0, 0.03, 0.1, 0.37)


def main() -> None:
    env = PandaEnv("reach", "JP", control_hz=240, profile="nominal", seed=0, controller_config={"velocity_scale": 0.5})
    try:
        for sigma in SIGMAS:
            rng = np.random.default_rng(0)
            errors, speeds = [], []
            env.reset(options={"episode_seed": 13})
            for k in range(200):
                a = np.clip(0.3 * np.sin(2 * np.pi * k / 120) + sigma * rng.standard_normal(7), -1.0, 1.0)
                env.step(a)
                errors.append(np.abs(env.sim.q - env.controller.control_target).mean())
                speeds.append(np.abs(env.sim.qd).max())
            print(f"JP action jitter sigma {sigma:4.2f}: mean |q - s(a)| {np.mean(errors):.3f} rad, "
                  f"max |qd| {np.max(speeds):5.2f} rad/s")
    finally:
        env.close()


if __name__ == "__main__":
    main()
