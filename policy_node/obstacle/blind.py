"""Does the obstacle task need the camera? What blind policies can do, against policies that see.

    python -m policy_node.obstacle.blind --layouts centred offset --episodes 200 \
        --out policy_node/obstacle/results/blind

A policy that does not see the obstacle (its latent zeroed, or another episode's) gets the same
observations in every episode until it touches the obstacle, and a touch ends the episode: the start
and the goal are fixed, so its actions are one open-loop script whatever the obstacle. Its success
rate is the share of obstacle samples that script's path misses (and the path must reach and hold
the goal). So each script of a family is run once in the scene with the obstacles parked
(``PandaSim.clear_obstacles``: the RMP space has no obstacle term, the path is the same until a
touch), and its path (the whole qpos at every physics step, 1 kHz) is then checked against each
held-out episode's obstacles by MuJoCo's own collision detection, exactly as the environment checks
it (``test_obstacle_blind`` replays scripts in the environment and gets the same outcomes).

Reported per layout (``sim_bridge.obstacles.LAYOUTS``):

- ``blind``: the family's best single script, i.e. the most a blind policy limited to this family
  reaches (a lower bound on the best blind policy);
- ``seeing``: the share of episodes that *some* script of the family passes, i.e. what a policy
  that sees the obstacle and picks one of these scripts reaches (a lower bound on the best seeing
  policy);
- the RMP baseline alone (a = 0) for the "true obstacle" check: it should collide nearly always.

The family: a = 0; a pulse on one joint (each of joints 1-6 in either direction, four strengths and
lengths) and then a = 0; random piecewise-constant scripts of three pieces (seeded).
"""
from __future__ import annotations

import argparse
import json
import shlex
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from policy_node.obstacle.evaluation import EVAL_SEED0
from policy_node.obstacle.latent import fresh_encoder

PULSES = ((1.0, 30), (1.0, 60), (0.5, 60), (1.0, 120))  # (|a| on the joint, policy steps)


@dataclass(frozen=True)
class Script:
    """Open-loop actions: ``pieces`` of (policy steps, action), then a = 0 to the episode's end."""

    name: str
    pieces: tuple[tuple[int, tuple[float, ...]], ...] = ()

    def action(self, k: int) -> np.ndarray:
        for steps, a in self.pieces:
            if k < steps:
                return np.asarray(a, dtype=np.float32)
            k -= steps
        return np.zeros(7, dtype=np.float32)


def script_family(n_random: int, seed: int = 0) -> list[Script]:
    family = [Script("a = 0")]
    for joint in range(6):
        for sign in (1.0, -1.0):
            for strength, steps in PULSES:
                a = np.zeros(7)
                a[joint] = sign * strength
                family.append(Script(f"joint {joint + 1} {sign * strength:+.1f} for {steps} steps",
                                     ((steps, tuple(a)),)))
    rng = np.random.default_rng(seed)
    for i in range(n_random):
        pieces = tuple((int(rng.integers(20, 81)), tuple(rng.uniform(-1, 1, 7))) for _ in range(3))
        family.append(Script(f"random {i}", pieces))
    return family


@dataclass
class ArmPath:
    """A script's path in the scene without obstacles: what the environment would check at each
    physics step (the state its contacts are computed at), and its ending without a touch."""

    qpos: np.ndarray  # (frames, nq)
    geom_xpos: np.ndarray  # (frames, arm geoms, 3)
    success: bool
    near_goal: bool


class BlindStudy:
    def __init__(self, layout: str = "centred", n_obstacles: int = 1) -> None:
        from policy_node.obstacle.env import PandaObstacleEnv

        self.layout = layout
        # Zero latents: nothing is rendered or encoded (the encoder only gives the latent's size); the
        # scripts ignore the observation anyway.
        encoder = fresh_encoder()
        self.env = PandaObstacleEnv(n_obstacles=n_obstacles, seed=0, encoder=encoder,
                                    latent_source=lambda k: np.zeros(encoder.latent_dim), obstacle_layout=layout)
        sim = self.env.sim
        self.arm_geoms = np.array(sorted(sim.arm_geoms))
        model = sim.model
        self.arm_reach = model.geom_rbound[self.arm_geoms] + model.geom_margin[self.arm_geoms]

    def free_path(self, script: Script, episode_seed: int = EVAL_SEED0) -> ArmPath:
        env, sim = self.env, self.env.sim
        env.reset(options={"episode_seed": episode_seed})
        sim.clear_obstacles()
        # The env checks, after each physics step, the contacts MuJoCo computed at that step's start.
        frames, geoms = [sim.data.qpos.copy()], [sim.data.geom_xpos[self.arm_geoms].copy()]

        def record() -> None:
            frames.append(sim.data.qpos.copy())
            geoms.append(sim.data.geom_xpos[self.arm_geoms].copy())

        env.physics_step_hook = record
        try:
            k, done, info = 0, False, {}
            while not done:
                _, _, terminated, truncated, info = env.step(script.action(k))
                k, done = k + 1, terminated or truncated
        finally:
            env.physics_step_hook = None
        if info.get("collision") or "physics_fault" in info:
            raise RuntimeError(f"{script.name}: the path without obstacles ended early ({info})")
        return ArmPath(np.array(frames[:-1]), np.array(geoms[:-1]), bool(info["is_success"]), bool(info["near_goal"]))

    def obstacles(self, episode_seed: int) -> list[dict]:
        self.env.core.reset(seed=episode_seed)
        return self.env.sim.obstacles()

    def collides(self, path: ArmPath, episode_seed: int, obstacles: list[dict]) -> bool:
        """Whether ``path`` touches the obstacles of ``episode_seed`` (``obstacles``: theirs, for the
        broad phase). Frames whose arm geoms are all farther from every obstacle than their bounding
        spheres are skipped; the others are checked by MuJoCo in order."""
        near = np.zeros(len(path.qpos), dtype=bool)
        for o in obstacles:
            distance = np.linalg.norm(path.geom_xpos - o["position"], axis=2)
            near |= np.any(distance <= self.arm_reach + o["bounding_radius"] + 0.01, axis=1)
        candidates = np.flatnonzero(near)
        if not len(candidates):
            return False
        sim = self.env.sim
        self.env.core.reset(seed=episode_seed)
        return any(sim.collides_at(path.qpos[i]) for i in candidates)


def study(layout: str, episodes: int, family: list[Script], seed0: int = EVAL_SEED0,
          progress: bool = True, n_obstacles: int = 1) -> dict:
    from tqdm import tqdm

    runner = BlindStudy(layout, n_obstacles)
    seeds = [seed0 + i for i in range(episodes)]
    scene = {s: runner.obstacles(s) for s in seeds}
    passed = np.zeros((len(family), episodes), dtype=bool)  # script passes episode: no touch, goal held
    touched = np.zeros((len(family), episodes), dtype=bool)
    rows = []
    for i, script in enumerate(tqdm(family, desc=f"{layout}: scripts", disable=not progress, file=sys.stderr)):
        path = runner.free_path(script)
        for j, s in enumerate(seeds):
            touched[i, j] = runner.collides(path, s, scene[s])
        passed[i] = ~touched[i] & path.success
        rows.append({"script": script.name, "free_path_success": path.success,
                     "success_rate": 100.0 * passed[i].mean(), "collision_rate": 100.0 * touched[i].mean()})
    best = int(np.argmax(passed.mean(axis=1)))
    order = np.argsort(-passed.mean(axis=1), kind="stable")
    return {"layout": layout, "obstacles": n_obstacles, "episodes": episodes, "episode_seeds": [seeds[0], seeds[-1]], "scripts": len(family),
            "baseline": rows[0],
            "blind": {"script": family[best].name, "success_rate": rows[best]["success_rate"],
                      "collision_rate": rows[best]["collision_rate"]},
            "blind_top5": [rows[k] for k in order[:5]],
            "seeing": {"success_rate": 100.0 * passed.any(axis=0).mean()},
            "scripts_reaching_the_goal_without_obstacles": int(sum(r["free_path_success"] for r in rows)),
            "per_script": rows}


def markdown(result: dict) -> str:
    lines = ["# Does the obstacle task need the camera? Blind against seeing scripts", "",
             "Regenerate: `" + result["command"] + "`", "",
             f"{result['layouts'][0]['obstacles']} obstacle(s), held-out episodes (the evaluation seeds), a family of "
             f"{result['layouts'][0]['scripts']} open-loop scripts "
             f"({result['layouts'][0]['scripts_reaching_the_goal_without_obstacles']} of them reach and hold the "
             "goal without obstacles). blind: the best single script (what a policy that cannot see the obstacle "
             "gets from this family); seeing: episodes some script passes (a policy that sees the obstacle and "
             "picks one). Success: no touch in the episode and the goal held 0.5 s.", "",
             "| layout | episodes | a = 0 collides | best blind script | blind success | seeing success |",
             "|---|---|---|---|---|---|"]
    for r in result["layouts"]:
        lines.append(f"| {r['layout']} | {r['episodes']} | {r['baseline']['collision_rate']:.1f} % | "
                     f"{r['blind']['script']} | **{r['blind']['success_rate']:.1f} %** | "
                     f"**{r['seeing']['success_rate']:.1f} %** |")
    for r in result["layouts"]:
        lines += ["", f"Top five blind scripts, {r['layout']}:", ""]
        lines += [f"- {t['script']}: {t['success_rate']:.1f} % success, {t['collision_rate']:.1f} % touch"
                  for t in r["blind_top5"]]
    lines.append("")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    from sim_bridge.obstacles import LAYOUTS

    p = argparse.ArgumentParser(prog="obstacle_blind", description=__doc__.split("\n\n")[0])
    p.add_argument("--layouts", nargs="+", choices=LAYOUTS, default=list(LAYOUTS))
    p.add_argument("--episodes", type=int, default=200, help="held-out episodes per layout")
    p.add_argument("--obstacles", type=int, choices=(1, 2, 3), default=1, help="obstacles per episode")
    p.add_argument("--random-scripts", type=int, default=48, help="random piecewise-constant scripts in the family")
    p.add_argument("--family-seed", type=int, default=0)
    p.add_argument("--no-progress", action="store_true")
    p.add_argument("--out", type=Path, required=True, help="output path without suffix (.json, .md)")
    a = p.parse_args(argv)
    if a.episodes < 1 or a.random_scripts < 0:
        p.error("--episodes must be at least 1 and --random-scripts at least 0")
    family = script_family(a.random_scripts, a.family_seed)
    result = {"command": "python -m policy_node.obstacle.blind " + shlex.join(sys.argv[1:] if argv is None else argv),
              "layouts": [study(layout, a.episodes, family, progress=not a.no_progress, n_obstacles=a.obstacles)
                          for layout in a.layouts]}
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.with_suffix(".json").write_text(json.dumps(result, indent=1) + "\n")
    a.out.with_suffix(".md").write_text(markdown(result))
    print(markdown(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
