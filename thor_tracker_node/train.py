"""Train the small SiamFC embedding on crops rendered from the push scene.

Data: ``instances`` random scenes; each instance fixes a box colour (any hue,
wood-textured), a table tint and a distractor choice, and renders ``views``
frames in which the box pose, the lighting and the arm change. A training
pair is an exemplar from one view and a search crop from another view of the
same instance, the target shifted by up to +-12 px in the search crop; labels
are SiamFC's: positive within 2 response cells (8 px) of the target, balanced
logistic loss. Render size alternates between 128 and 256 px so both the
camera's default resolution and the benchmark's are seen.

Usage: python -m thor_tracker_node.train [--minutes 18] [--instances 700] [--out weights/siamfc_small.pt]
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from thor_tracker_node.crops import context_size, crop_resized
from thor_tracker_node.geometry import box_center
from thor_tracker_node.sequences import TABLE_HIGH, TABLE_LOW
from thor_tracker_node.siamfc_net import (DEFAULT_WEIGHTS, EXEMPLAR_SIZE, INSTANCE_SIZE,
                                          RESPONSE_SIZE, TOTAL_STRIDE)

if TYPE_CHECKING:
    import torch

CONTEXT = 0.5
SHIFT = 12  # px in the search crop
STORED = INSTANCE_SIZE + 2 * SHIFT
DATA_SEED_TAG = 99  # keeps training scenes apart from the benchmark's (kind index, seed) streams


def render_instances(n_instances: int, views: int, seed: int, with_boxes: bool = False
                     ) -> tuple[np.ndarray, np.ndarray] | tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exemplar crops (N, 63, 63, 3) and enlarged search crops (N, STORED, STORED, 3), N = instances * views.

    ``with_boxes``: also the target's (w, h) in search-crop px (N, 2), which the SiamRPN's box
    regression needs (:mod:`train_rpn`); the random stream is the same either way."""
    from tqdm import tqdm

    from thor_tracker_node.scene_render import SceneRenderer
    scenes = {128: SceneRenderer(128, 128), 256: SceneRenderer(256, 256)}
    rng = np.random.default_rng([DATA_SEED_TAG, seed])
    ex = np.empty((n_instances * views, EXEMPLAR_SIZE, EXEMPLAR_SIZE, 3), np.uint8)
    se = np.empty((n_instances * views, STORED, STORED, 3), np.uint8)
    wh = np.empty((n_instances * views, 2))
    k = 0
    for inst in tqdm(range(n_instances), desc="render training views"):
        scene = scenes[128 if inst % 2 else 256]
        box_rgb = rng.uniform(0.15, 1.2, 3)
        dis_rgb = np.clip(box_rgb * rng.uniform(0.7, 1.3, 3), 0, 1.2) if rng.random() < 0.5 \
            else rng.uniform(0.15, 1.2, 3)
        scene.set_appearance(box_rgb, dis_rgb, rng.uniform(0.6, 1.0, 3))
        use_dis = rng.random() < 0.5
        xy = rng.uniform(TABLE_LOW, TABLE_HIGH)
        for _ in range(views):
            xy = np.clip(xy + rng.normal(0, 0.05, 2), TABLE_LOW, TABLE_HIGH)
            roll = rng.choice([0.0, 0.0, rng.uniform(-np.pi / 2, np.pi / 2)])
            scene.set_box(xy, rng.uniform(-np.pi, np.pi), roll)
            if use_dis:
                ang = rng.uniform(0, 2 * np.pi)
                scene.set_distractor(xy + rng.uniform(0.09, 0.2) * np.array([np.cos(ang), np.sin(ang)]),
                                     rng.uniform(-np.pi, np.pi))
            else:
                scene.set_distractor(None)
            scene.set_lighting(rng.uniform(0.1, 2.0, 2), rng.uniform(0.4, 1.0, (2, 3)),
                               rng.uniform(0.15, 1.2))
            if rng.random() < 0.4:
                cam = scene.camera()
                box_pos, _ = scene.box_pose()
                target = box_pos + rng.uniform(0.15, 0.35) * (cam.position - box_pos)
                target[1] += rng.normal(0, 0.06)
                scene.reach(target)
            else:
                scene.reach(np.array([rng.uniform(0.3, 0.5), rng.uniform(-0.3, 0.3),
                                      rng.uniform(0.35, 0.6)]))
            image = scene.render()
            box = scene.gt_box()
            avg = image.reshape(-1, 3).mean(axis=0)
            center = box_center(box)
            z_sz = context_size(box[2:], CONTEXT)
            x_sz = z_sz * INSTANCE_SIZE / EXEMPLAR_SIZE * rng.uniform(0.9, 1.1)
            ex[k] = crop_resized(image, center, z_sz, EXEMPLAR_SIZE, avg)
            se[k] = crop_resized(image, center, x_sz * STORED / INSTANCE_SIZE, STORED, avg)
            wh[k] = box[2:] * INSTANCE_SIZE / x_sz
            k += 1
    for scene in scenes.values():
        scene.close()
    return (ex, se, wh) if with_boxes else (ex, se)


def labels(shift_xy: np.ndarray) -> tuple[torch.Tensor, torch.Tensor]:
    """SiamFC's balanced logistic labels for targets displaced by shift_xy (B, 2) px."""
    import torch
    r = (np.arange(RESPONSE_SIZE) - RESPONSE_SIZE // 2) * TOTAL_STRIDE
    dx = r[None, None, :] - shift_xy[:, 0, None, None]
    dy = r[None, :, None] - shift_xy[:, 1, None, None]
    pos = (np.hypot(dx, dy) <= 2 * TOTAL_STRIDE).astype(np.float32)
    n_pos = pos.sum(axis=(1, 2), keepdims=True)
    n_neg = pos.size / len(pos) - n_pos
    weight = np.where(pos > 0, 0.5 / n_pos, 0.5 / n_neg).astype(np.float32)
    return torch.from_numpy(pos[:, None]), torch.from_numpy(weight[:, None])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m thor_tracker_node.train",
                                     description="Train the small SiamFC embedding on rendered crops.")
    parser.add_argument("--minutes", type=float, default=18.0, help="training wall-time budget")
    parser.add_argument("--max-steps", type=int, default=100000)
    parser.add_argument("--instances", type=int, default=700)
    parser.add_argument("--views", type=int, default=4)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--batch", type=int, default=32)
    parser.add_argument("--lr", type=float, default=2e-3)
    parser.add_argument("--width", type=int, default=24)
    parser.add_argument("--out", type=Path, default=DEFAULT_WEIGHTS)
    args = parser.parse_args(argv)

    import torch
    import torch.nn.functional as F
    from tqdm import tqdm

    from thor_tracker_node.siamfc_net import SiamEmbedding, pairwise_correlate
    torch.set_num_threads(1)
    torch.manual_seed(args.seed)
    t_start = time.time()
    ex, se = render_instances(args.instances, args.views, args.seed)
    render_s = time.time() - t_start
    rng = np.random.default_rng(args.seed)
    net = SiamEmbedding(width=args.width)
    opt = torch.optim.Adam(net.parameters(), lr=args.lr, weight_decay=1e-5)
    budget = args.minutes * 60.0
    t_train = time.time()
    history = []
    step = 0
    bar = tqdm(total=int(budget), desc="train (s)", unit="s")
    n = len(ex)
    while step < args.max_steps and time.time() - t_train < budget:
        frac = (time.time() - t_train) / budget
        for group in opt.param_groups:
            group["lr"] = args.lr * 0.5 * (1 + math.cos(math.pi * min(frac, 1.0)))
        inst = rng.integers(0, n // args.views, args.batch)
        iz = inst * args.views + rng.integers(0, args.views, args.batch)
        ix = inst * args.views + rng.integers(0, args.views, args.batch)
        shift = rng.integers(-SHIFT, SHIFT + 1, (args.batch, 2))
        z = torch.from_numpy(ex[iz]).permute(0, 3, 1, 2).float()
        xs = np.stack([se[i, SHIFT - sy:SHIFT - sy + INSTANCE_SIZE, SHIFT - sx:SHIFT - sx + INSTANCE_SIZE]
                       for i, (sx, sy) in zip(ix, shift)])
        x = torch.from_numpy(xs).permute(0, 3, 1, 2).float()
        flip = torch.from_numpy(rng.random(args.batch) < 0.5)
        z[flip] = z[flip].flip(-1)
        x[flip] = x[flip].flip(-1)
        shift[flip.numpy(), 0] *= -1
        gain = torch.from_numpy(rng.uniform(0.7, 1.3, (args.batch, 1, 1, 1))).float()
        z = (z * gain).clamp(0, 255)
        x = (x * gain).clamp(0, 255)
        target, weight = labels(shift.astype(float))
        logits = pairwise_correlate(net(x), net(z)) * net.adjust_scale + net.adjust_bias
        loss = F.binary_cross_entropy_with_logits(logits, target, weight, reduction="sum") / args.batch
        opt.zero_grad()
        loss.backward()
        opt.step()
        step += 1
        history.append(loss.item())
        bar.n = int(time.time() - t_train)
        bar.set_postfix(step=step, loss=f"{np.mean(history[-50:]):.4f}")
        bar.refresh()
    bar.close()
    train_s = time.time() - t_train
    args.out.parent.mkdir(parents=True, exist_ok=True)
    state = {k: v for k, v in net.state_dict().items()}
    state["width"] = torch.tensor(args.width)
    torch.save(state, args.out)
    curve = [float(np.mean(history[i:i + 100])) for i in range(0, len(history), 100)]
    manifest = {
        "weights": args.out.name,
        "command": "nice -n 10 python -m thor_tracker_node.train " + " ".join(sys.argv[1:] if argv is None else argv),
        "data": {"generator": "thor_tracker_node.train.render_instances",
                 "rng": f"numpy default_rng([{DATA_SEED_TAG}, {args.seed}])",
                 "instances": args.instances, "views_per_instance": args.views,
                 "render_sizes": [128, 256], "render_seconds": round(render_s, 1),
                 "note": "benchmark sequences use default_rng([kind index, seed]): disjoint streams"},
        "model": {"backbone": "conv5x5/2-pool-conv3-conv3-conv3, no padding", "width": args.width,
                  "parameters": int(sum(p.numel() for p in net.parameters())),
                  "exemplar": EXEMPLAR_SIZE, "instance": INSTANCE_SIZE, "total_stride": TOTAL_STRIDE},
        "training": {"steps": step, "batch": args.batch, "lr": args.lr, "schedule": "cosine",
                     "threads": 1, "train_seconds": round(train_s, 1),
                     "loss_first_100": curve[0] if curve else None,
                     "loss_last_100": float(np.mean(history[-100:])) if history else None,
                     "loss_every_100_steps": [round(c, 4) for c in curve]},
        "bigger_budget": ("more rendered instances (tens of thousands of views, also textured "
                          "distractors of other shapes), a wider backbone (64-128 channels) trained "
                          "for 50k+ steps on a GPU, and hard negative pairs (search crops without "
                          "the target) so the score also calibrates lost-track detection"),
    }
    (args.out.parent / "manifest.json").write_text(json.dumps(manifest, indent=2) + "\n")
    print(f"saved {args.out} after {step} steps; loss {manifest['training']['loss_last_100']:.4f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
