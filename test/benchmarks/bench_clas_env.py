"""Benchmark of the CLAS lifting environments (prints figures; not a test).

Target (issue #23): a dual-arm-lift environment step (one 50 ms policy step, 25 physics steps of 2 ms)
costs about 1 ms. Printed per scene: the environment step with uniform random actions, the bare
``mj_step`` it contains, the step with a scripted coordinated lift (the pot held up, the constraint
solver busy), reset and construction, and the latent action model's ELBO update at batch 256; for
dual-arm-lift also the step through the deployment's controllers (``clas_train --control controller``,
:class:`clas.deployed_env.DeployedLiftEnv`: 50 physics steps of 1 ms, two 1 kHz JV controllers with their
safety layer) and the velocity-actuator step at the same 1 ms physics.
"""
from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path[:0] = [str(ROOT), str(ROOT / "test")]

import mujoco  # noqa: E402
import torch  # noqa: E402

from clas.config import LatentModelConfig  # noqa: E402
from clas.deployed_env import DeployedLiftEnv  # noqa: E402
from clas.envs import make_env  # noqa: E402
from clas.model import LatentActionModel  # noqa: E402
from test_clas_envs import tcp_velocity_action  # noqa: E402


def best_of(repeats: int, fn, n: int) -> float:
    """Fastest of ``repeats`` runs of ``n`` calls, per call, in seconds (the least disturbed run)."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn(n)
        times.append((time.perf_counter() - start) / n)
    return min(times)


def bench_scene(scene: str) -> None:
    start = time.perf_counter()
    env = make_env(scene)
    build = time.perf_counter() - start
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (1000, *env.action_space.shape))

    def random_steps(n: int) -> None:
        for k in range(n):
            _, _, _, truncated, _ = env.step(actions[k % len(actions)])
            if truncated:
                env.reset(seed=k)

    def bare(n: int) -> None:
        for _ in range(n):
            mujoco.mj_step(env.model, env.data)

    def lifting(n: int) -> None:
        env.reset(seed=1)
        for _ in range(n):
            env.step(tcp_velocity_action(env, range(env.n_arms), 0.1 if env.pot_height() < 0.4 else 0.0))

    def resets(n: int) -> None:
        for k in range(n):
            env.reset(seed=k)

    step = best_of(3, random_steps, 1000)
    env.reset(seed=0)
    random_steps(100)
    physics = best_of(3, bare, 5000)
    lift = best_of(3, lifting, 200)
    reset = best_of(3, resets, 200)
    print(f"{scene}: env step (random actions) {step * 1e3:.3f} ms = {1 / step:.0f} steps/s; "
          f"mj_step {physics * 1e6:.1f} us x {env.substeps}; scripted lift step {lift * 1e3:.3f} ms "
          f"(incl. the Jacobian script); reset {reset * 1e3:.3f} ms; construction {build * 1e3:.0f} ms")


def bench_deployed() -> None:
    rng = np.random.default_rng(0)
    for name, env in (("velocity actuators, 1 ms physics", make_env("dual-arm-lift", physics_dt=0.001)),
                      ("deployment's controllers (safety layer on), 1 ms physics", DeployedLiftEnv())):
        env.reset(seed=0)
        actions = rng.uniform(-1, 1, (1000, *env.action_space.shape))

        def random_steps(n: int) -> None:
            for k in range(n):
                _, _, terminated, truncated, _ = env.step(actions[k % len(actions)])
                if terminated or truncated:
                    env.reset(seed=k)

        step = best_of(3, random_steps, 200)
        print(f"dual-arm-lift through {name}: env step (random actions) {step * 1e3:.2f} ms = {1 / step:.0f} steps/s")


def bench_model(n_agents: int) -> None:
    cfg = LatentModelConfig(n_agents=n_agents)
    model = LatentActionModel(cfg)
    opt = torch.optim.Adam(model.parameters(), lr=cfg.lr)
    batch = 256
    obs, central = torch.randn(batch, n_agents, cfg.agent_obs_dim), torch.randn(batch, cfg.central_obs_dim)
    acts = torch.rand(batch, n_agents, cfg.agent_action_dim) * 2 - 1

    def updates(n: int) -> None:
        for _ in range(n):
            loss = model.elbo(obs, central, acts).loss()
            opt.zero_grad()
            loss.backward()
            opt.step()

    per = best_of(3, updates, 20)
    print(f"latent model, {n_agents} agents, batch {batch}, {torch.get_num_threads()} torch thread(s): "
          f"ELBO update {per * 1e3:.1f} ms")


def main() -> None:
    torch.set_flush_denormal(True)
    torch.set_num_threads(1)
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs; mujoco {mujoco.__version__}")
    for scene in ("dual-arm-lift", "four-arm-lift"):
        bench_scene(scene)
    bench_deployed()
    for n in (2, 4):
        bench_model(n)


if __name__ == "__main__":
    main()
