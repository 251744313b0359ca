"""Image datasets of the obstacle scene, collected by Brownian motion (chapter 7).

Short episodes: every episode re-samples the obstacles (kind, pose, size,
colour, through ``PandaSim.reset``) and a start posture, then the arm moves by
Brownian-motion joint velocities while the scene camera takes 128x128 RGB
images. A dataset is one compressed ``.npz`` (images and per-image labels used
only for evaluation) and a ``.json`` manifest beside it with the seed and
every scene and collection parameter, so ``collect`` with that manifest's
arguments regenerates it exactly.
"""
from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from vae_encoder_node.brownian import BrownianConfig, BrownianJointVelocity
from vae_encoder_node.model import IMAGE_SIZE
from sim_bridge.obstacles import KINDS as OBSTACLE_KINDS
from sim_bridge.obstacles import LAYOUTS as OBSTACLE_LAYOUTS
from sim_bridge.obstacles import MAX_OBSTACLES

if TYPE_CHECKING:
    from sim_bridge.simulation import PandaSim

NO_OBSTACLE = -1


@dataclass(frozen=True)
class CollectionConfig:
    n_images: int = 8000
    seed: int = 0
    scene: str = "obstacle"
    n_obstacles: tuple[int, ...] = (1, 3)  # episode k uses n_obstacles[k % len]: one and three, as chapter 7
    # Layouts of the first obstacle (sim_bridge.obstacles), in turn after the counts: episode k uses
    # scenes()[k % len]. A policy trained on a layout reads a latent of scenes like its own.
    layouts: tuple[str, ...] = ("centred",)
    episode_duration: float = 0.8  # s; short, so that many obstacle sets appear
    image_period: float = 0.04     # s between images (25 Hz)
    image_size: int = IMAGE_SIZE
    brownian: BrownianConfig = BrownianConfig()

    def __post_init__(self) -> None:
        if self.n_images < 1:
            raise ValueError("n_images must be >= 1")
        if not 0 < self.image_period <= self.episode_duration:
            raise ValueError("need 0 < image_period <= episode_duration")
        if not self.n_obstacles or any(n not in range(1, MAX_OBSTACLES + 1) for n in self.n_obstacles):
            raise ValueError(f"every n_obstacles must be 1..{MAX_OBSTACLES}, got {self.n_obstacles}")
        if not self.layouts or any(layout not in OBSTACLE_LAYOUTS for layout in self.layouts):
            raise ValueError(f"every layout must be one of {', '.join(OBSTACLE_LAYOUTS)}, got {self.layouts}")

    def scenes(self) -> list[tuple[int, str]]:
        """(obstacle count, layout) of episode k at index k % len: the counts in turn within each layout."""
        return [(n, layout) for layout in self.layouts for n in self.n_obstacles]

    @property
    def images_per_episode(self) -> int:
        return int(round(self.episode_duration / self.image_period))

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass
class ImageDataset:
    images: np.ndarray              # (N, H, W, 3) uint8
    episode: np.ndarray             # (N,) int
    q: np.ndarray                   # (N, 7) joint positions, rad
    obstacle_kind: np.ndarray       # (N, slots) index into OBSTACLE_KINDS, -1 unused
    obstacle_position: np.ndarray   # (N, slots, 3) world frame, m
    obstacle_size: np.ndarray       # (N, slots, 3) MuJoCo geom size, m
    manifest: dict

    def __len__(self) -> int:
        return len(self.images)

    def subset(self, index: np.ndarray) -> ImageDataset:
        return ImageDataset(self.images[index], self.episode[index], self.q[index],
                            self.obstacle_kind[index], self.obstacle_position[index],
                            self.obstacle_size[index], self.manifest)

    def split(self, held_out_fraction: float, seed: int = 0) -> tuple[ImageDataset, ImageDataset]:
        """Split by whole episodes, so no held-out image has a near-twin in training."""
        episodes = np.unique(self.episode)
        rng = np.random.default_rng(seed)
        n_held = max(1, int(round(held_out_fraction * len(episodes))))
        held = rng.choice(episodes, size=n_held, replace=False)
        mask = np.isin(self.episode, held)
        return self.subset(np.flatnonzero(~mask)), self.subset(np.flatnonzero(mask))


def _obstacle_arrays(sim: PandaSim, slots: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    kind = np.full(slots, NO_OBSTACLE, dtype=np.int8)
    position = np.zeros((slots, 3))
    size = np.zeros((slots, 3))
    for i, obstacle in enumerate(sim.obstacles()[:slots]):
        kind[i] = OBSTACLE_KINDS.index(obstacle["kind"])
        position[i] = obstacle["position"]
        s = np.ravel(obstacle["size"])
        size[i, :len(s)] = s
    return kind, position, size


def make_sims(config: CollectionConfig) -> list:
    """One simulation per entry of ``config.scenes()`` (PandaSim fixes count and layout at construction)."""
    from sim_bridge.simulation import PandaSim
    if config.scene == "obstacle":
        return [PandaSim("obstacle", config.seed, n_obstacles=n, obstacle_layout=layout)
                for n, layout in config.scenes()]
    return [PandaSim(config.scene, config.seed)]


def collect(config: CollectionConfig, progress: bool = True) -> ImageDataset:
    """Render ``config.n_images`` images of Brownian-motion episodes."""
    from sim_bridge.simulation import PHYSICS_DT
    from tqdm import tqdm

    sims = make_sims(config)
    rng = np.random.default_rng(config.seed)
    motion = BrownianJointVelocity(config.brownian, rng)
    n, slots = config.n_images, MAX_OBSTACLES
    size = config.image_size
    out = ImageDataset(
        images=np.empty((n, size, size, 3), np.uint8), episode=np.empty(n, np.int32),
        q=np.empty((n, 7)), obstacle_kind=np.empty((n, slots), np.int8),
        obstacle_position=np.empty((n, slots, 3)), obstacle_size=np.empty((n, slots, 3)),
        manifest={})
    steps_per_image = int(round(config.image_period / PHYSICS_DT))
    started = time.monotonic()
    i, episode = 0, 0
    bar = tqdm(total=n, desc="collecting images", unit="img", disable=not progress)
    try:
        while i < n:
            # One seed stream per episode keeps episode k reproducible on its own.
            sim = sims[episode % len(sims)]
            q0 = motion.start_posture()
            sim.reset(seed=config.seed * 1_000_003 + episode, q0=q0)
            motion.reset(q0)
            kind, position, osize = _obstacle_arrays(sim, slots)
            for _ in range(config.images_per_episode):
                if i >= n:
                    break
                for _ in range(steps_per_image):
                    sim.step(motion.torque(sim.q, sim.qd, PHYSICS_DT))
                out.images[i] = sim.render(size, size)
                out.episode[i], out.q[i] = episode, sim.q
                out.obstacle_kind[i], out.obstacle_position[i], out.obstacle_size[i] = kind, position, osize
                i += 1
                bar.update(1)
            episode += 1
    finally:
        bar.close()
        for sim in sims:
            sim.close()
    out.manifest = {"format": "panda_rl beta-VAE image dataset v1",
                    "collection": config.to_dict(), "episodes": episode,
                    "obstacle_kinds": list(OBSTACLE_KINDS),
                    "collection_seconds": round(time.monotonic() - started, 1)}
    return out


def save(dataset: ImageDataset, path: Path) -> Path:
    """Write ``path`` (.npz) and its manifest ``path.with_suffix('.json')``."""
    path = Path(path).with_suffix(".npz")
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(path, images=dataset.images, episode=dataset.episode, q=dataset.q,
                        obstacle_kind=dataset.obstacle_kind,
                        obstacle_position=dataset.obstacle_position,
                        obstacle_size=dataset.obstacle_size)
    manifest = {**dataset.manifest, "images": len(dataset), "file": path.name,
                "image_shape": list(dataset.images.shape[1:])}
    path.with_suffix(".json").write_text(json.dumps(manifest, indent=2) + "\n")
    return path


def load(path: Path) -> ImageDataset:
    path = Path(path).with_suffix(".npz")
    if not path.is_file():
        raise FileNotFoundError(f"no dataset at {path}: collect one with `vae_collect --out {path}`")
    manifest_path = path.with_suffix(".json")
    manifest = json.loads(manifest_path.read_text()) if manifest_path.is_file() else {}
    with np.load(path) as f:
        return ImageDataset(f["images"], f["episode"], f["q"], f["obstacle_kind"],
                            f["obstacle_position"], f["obstacle_size"], manifest)
