"""Commands of the perception encoder: vae_collect, vae_train, vae_evaluate.

Offline tools, not nodes: plain argparse options. Every default is the
shipped model's, so ``vae_collect && vae_train`` rebuilds it.
"""
from __future__ import annotations

import argparse
import hashlib
import json
import os
import shlex
import sys
import time
from pathlib import Path
from panda_common.paths import data_path, work_dir

REPO_ROOT = work_dir()
DEFAULT_DATASET = REPO_ROOT / "runs" / "vae" / "dataset.npz"
WEIGHTS_DIR = data_path("vae_encoder_node", "weights")
DEFAULT_WEIGHTS = WEIGHTS_DIR / "vae_encoder.pt"
BIGGER_BUDGET = (
    "With more compute: 50-100k images (vae_collect --images 80000, ~5 min render per 10k) "
    "including the 3-obstacle scene, 20-50k steps (vae_train --steps 30000 --anneal-steps 20000), "
    "a longer capacity ramp and a larger latent; expect sharper reconstructions of the obstacle "
    "texture and the fingers, which this budget blurs.")


def _threads(n: int) -> None:
    import torch
    torch.set_num_threads(n)


def collect_main(argv: list[str] | None = None) -> int:
    # Headless machines: EGL unless the caller chose another MuJoCo GL backend (before mujoco loads).
    os.environ.setdefault("MUJOCO_GL", "egl")
    from vae_encoder_node.brownian import BrownianConfig
    from vae_encoder_node.dataset import OBSTACLE_LAYOUTS, CollectionConfig

    d, b = CollectionConfig(), BrownianConfig()
    p = argparse.ArgumentParser(prog="vae_collect", description=(
        "Collect 128x128 camera images of the obstacle scene by Brownian-motion joint velocities "
        "in short episodes (obstacles re-sampled every episode); writes DATASET.npz and DATASET.json."))
    p.add_argument("--out", type=Path, default=DEFAULT_DATASET, help="dataset path (.npz)")
    p.add_argument("--images", type=int, default=d.n_images, help="number of images")
    p.add_argument("--seed", type=int, default=d.seed)
    p.add_argument("--scene", default=d.scene, help="sim scene (obstacle; reach/push for checks)")
    p.add_argument("--n-obstacles", type=int, nargs="+", default=list(d.n_obstacles),
                   help="obstacle counts, used in turn episode by episode")
    p.add_argument("--layouts", nargs="+", default=list(d.layouts), choices=OBSTACLE_LAYOUTS,
                   help="layouts of the first obstacle (sim_bridge.obstacles), in turn after the counts")
    p.add_argument("--episode-duration", type=float, default=d.episode_duration, help="s")
    p.add_argument("--image-period", type=float, default=d.image_period, help="s between images")
    p.add_argument("--diffusion", type=float, default=b.diffusion, help="rad/s per sqrt(s)")
    p.add_argument("--velocity-fraction", type=float, default=b.velocity_fraction)
    p.add_argument("--start-spread", type=float, default=b.start_spread, help="rad")
    a = p.parse_args(argv)
    from vae_encoder_node import dataset as ds
    try:
        config = CollectionConfig(
            n_images=a.images, seed=a.seed, scene=a.scene, n_obstacles=tuple(a.n_obstacles),
            layouts=tuple(a.layouts), episode_duration=a.episode_duration, image_period=a.image_period,
            brownian=BrownianConfig(a.diffusion, a.velocity_fraction, a.start_spread))
    except ValueError as e:
        p.error(str(e))
    data = ds.collect(config)
    data.manifest["command"] = shlex.join(["vae_collect", *(sys.argv[1:] if argv is None else argv)])
    path = ds.save(data, a.out)
    print(f"wrote {len(data)} images of {data.manifest['episodes']} episodes to {path} "
          f"({data.manifest['collection_seconds']} s)")
    return 0


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _total_steps(manifest: dict | None) -> int:
    return 0 if manifest is None else int(manifest.get("total_steps", manifest["training"]["steps"]))


def train_main(argv: list[str] | None = None) -> int:
    from vae_encoder_node.losses import CapacitySchedule
    from vae_encoder_node.training import TrainConfig

    t, s = TrainConfig(), CapacitySchedule()
    p = argparse.ArgumentParser(prog="vae_train", description=(
        "Train the beta-VAE (thesis B.2.2.1) on a collected dataset, evaluate it on held-out "
        "episodes and write weights, manifest and PNGs."))
    p.add_argument("--dataset", type=Path, default=DEFAULT_DATASET)
    p.add_argument("--out", type=Path, default=DEFAULT_WEIGHTS, help="weights file (.pt)")
    p.add_argument("--steps", type=int, default=t.steps)
    p.add_argument("--batch-size", type=int, default=t.batch_size)
    p.add_argument("--lr", type=float, default=t.learning_rate)
    p.add_argument("--latent-dim", type=int, default=16)
    p.add_argument("--gamma", type=float, default=s.gamma, help="capacity-term weight")
    p.add_argument("--capacity-max", type=float, default=s.capacity_max, help="nats")
    p.add_argument("--anneal-steps", type=int, default=s.anneal_steps,
                   help="steps of capacity annealing; the rest optimise the plain ELBO")
    p.add_argument("--init", type=Path, default=None,
                   help="continue from these weights (and their manifest) instead of a fresh model")
    p.add_argument("--held-out", type=float, default=0.1, help="fraction of episodes held out")
    p.add_argument("--seed", type=int, default=t.seed)
    p.add_argument("--threads", type=int, default=1, help="torch CPU threads")
    a = p.parse_args(argv)

    import numpy as np
    import torch

    from vae_encoder_node import dataset as ds
    from vae_encoder_node.evaluation import (plot_reconstructions, plot_training_curves,
                                                   plot_traversals)
    from vae_encoder_node.model import BetaVAE, VAEConfig, save_checkpoint
    from vae_encoder_node.training import evaluate, mean_image_mse, train

    _threads(a.threads)
    if a.anneal_steps > a.steps:
        p.error(f"--anneal-steps {a.anneal_steps} > --steps {a.steps}: the run would never reach the ELBO")
    try:
        schedule = CapacitySchedule(a.gamma, a.capacity_max, a.anneal_steps)
        config = TrainConfig(steps=a.steps, batch_size=a.batch_size, learning_rate=a.lr,
                             seed=a.seed, schedule=schedule)
    except ValueError as e:
        p.error(str(e))
    data = ds.load(a.dataset)
    train_set, held_set = data.split(a.held_out, seed=a.seed)
    print(f"dataset {a.dataset}: {len(train_set)} training, {len(held_set)} held-out images")
    torch.manual_seed(a.seed)
    mean_image = torch.from_numpy(train_set.images.astype(np.float32).mean(0).round().astype(np.uint8))
    previous = None
    if a.init is not None:
        from vae_encoder_node.model import load_checkpoint
        model, _ = load_checkpoint(a.init)
        manifest_path = a.init.with_name(a.init.stem + "_manifest.json")
        previous = json.loads(manifest_path.read_text()) if manifest_path.is_file() else None
    else:
        model = BetaVAE(VAEConfig(latent_dim=a.latent_dim))
        model.decoder.init_output_bias(mean_image)
    out = a.out.with_suffix(".pt")
    out.parent.mkdir(parents=True, exist_ok=True)
    started = time.monotonic()
    history = train(model, train_set, held_set, config, log_path=out.with_name(out.stem + "_log.csv"))
    seconds = time.monotonic() - started
    metrics = evaluate(model, held_set.images)
    baseline = mean_image_mse(train_set.images, held_set.images)
    save_checkpoint(model, out, {"mean_image": mean_image})
    ranked = [int(i) for i in np.argsort(metrics.kl_per_dimension)[::-1]]
    sample = held_set.images[np.linspace(0, len(held_set) - 1, 8).astype(int)]
    pictures = {
        "reconstructions": plot_reconstructions(model, sample, out.with_name(out.stem + "_reconstructions.png")),
        "traversals": plot_traversals(model, held_set.images[0], ranked[:6],
                                      out.with_name(out.stem + "_traversals.png"), metrics.kl_per_dimension),
        "training_curves": plot_training_curves(history, out.with_name(out.stem + "_training.png")),
    }
    manifest = {
        "weights": out.name, "sha256": _sha256(out), "bytes": out.stat().st_size,
        "command": shlex.join(["vae_train", *(sys.argv[1:] if argv is None else argv)]),
        "dataset": {"path": str(a.dataset), "images": len(data), "training_images": len(train_set),
                    "held_out_images": len(held_set), "held_out_split": "whole episodes",
                    "collection": data.manifest.get("collection"),
                    "collection_command": data.manifest.get("command")},
        "model": model.config.to_dict(), "training": config.to_dict(),
        "torch_threads": a.threads, "torch": torch.__version__,
        "training_seconds": round(seconds, 1),
        "initialised_from": None if previous is None else {
            "command": previous.get("command"), "training": previous.get("training"),
            "training_seconds": previous.get("training_seconds"), "held_out": previous.get("held_out"),
            "initialised_from": previous.get("initialised_from")},
        "total_steps": a.steps + _total_steps(previous),
        "training_images_per_second": round(a.steps * min(a.batch_size, len(train_set)) / seconds, 1),
        "final_train_row": history[-1],
        "held_out": metrics.to_dict(), "held_out_mean_image_mse": baseline,
        "latent_dims_by_kl": ranked,
        "pictures": {k: v.name for k, v in pictures.items()},
        "bigger_budget": BIGGER_BUDGET,
    }
    out.with_name(out.stem + "_manifest.json").write_text(json.dumps(manifest, indent=2) + "\n")
    print(json.dumps({"held_out": {k: v for k, v in metrics.to_dict().items() if k != "kl_per_dimension"},
                      "held_out_mean_image_mse": baseline, "training_seconds": round(seconds, 1)}, indent=2))
    return 0


def evaluate_main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="vae_evaluate", description=(
        "Evaluate beta-VAE weights on a dataset: held-out reconstruction error and KL, "
        "the mean-image baseline, and PNGs of reconstructions and latent traversals."))
    p.add_argument("--weights", type=Path, default=DEFAULT_WEIGHTS)
    p.add_argument("--dataset", type=Path, default=DEFAULT_DATASET)
    p.add_argument("--out-dir", type=Path, default=REPO_ROOT / "runs" / "vae")
    p.add_argument("--threads", type=int, default=1)
    a = p.parse_args(argv)

    import numpy as np

    from vae_encoder_node import dataset as ds
    from vae_encoder_node.encoder import LatentEncoder
    from vae_encoder_node.evaluation import plot_reconstructions, plot_traversals
    from vae_encoder_node.training import evaluate

    _threads(a.threads)
    encoder = LatentEncoder(a.weights)
    data = ds.load(a.dataset)
    metrics = evaluate(encoder.vae, data.images)
    result = {"images": len(data), **{k: v for k, v in metrics.to_dict().items()}}
    if encoder.mean_image is not None:
        mean = encoder.mean_image.astype(np.float64) / 255.0
        result["mean_image_mse"] = float(((data.images / 255.0 - mean) ** 2).mean())
    a.out_dir.mkdir(parents=True, exist_ok=True)
    ranked = [int(i) for i in np.argsort(metrics.kl_per_dimension)[::-1]]
    plot_reconstructions(encoder.vae, data.images[np.linspace(0, len(data) - 1, 8).astype(int)],
                         a.out_dir / "reconstructions.png")
    plot_traversals(encoder.vae, data.images[0], ranked[:6], a.out_dir / "traversals.png",
                    metrics.kl_per_dimension)
    (a.out_dir / "evaluation.json").write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result, indent=2))
    return 0
