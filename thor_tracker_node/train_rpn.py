"""Train the small SiamRPN (:mod:`siamrpn_net`) on crops rendered from the push scene.

Data: SiamFC's generator (:func:`thor_tracker_node.train.render_instances`,
same scenes and random stream), which also returns the target's size in the
search crop. A training pair is an exemplar from one view and a search crop
from another view of the same instance; the search crop is warped by a random
shift of up to +-``--shift`` px and a random scale in [1 / ``--scale-jitter``,
``--scale-jitter``] so the box regression sees displacement and scale
change. Labels are SiamRPN's (Li et al. 2018): anchors with IoU > 0.6 with the
target positive, < 0.3 negative, 64 sampled per pair with at most 16
positives; loss = cross-entropy (positives and negatives averaged separately,
then averaged, pysot's balance) + 1.2 x smooth-L1 (beta 1/9, Faster R-CNN's
sigma 3) of the positives' normalized box deltas.

The backbone starts from the shipped SiamFC embedding (``--init-backbone``),
in the role of SiamRPN's ImageNet-pretrained AlexNet, and learns at
``--backbone-lr-scale`` x the head's rate.

Usage: nice -n 10 python -m thor_tracker_node.train_rpn [--minutes 12] [--instances 1200]
"""
from __future__ import annotations

import argparse
import hashlib
import json
import math
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from thor_tracker_node.siamfc_net import DEFAULT_WEIGHTS as SIAMFC_WEIGHTS
from thor_tracker_node.siamrpn_net import (ANCHOR_RATIOS, ANCHOR_SCALE, DEFAULT_RPN_WEIGHTS, EXEMPLAR_SIZE,
                                           INSTANCE_SIZE, TOTAL_STRIDE, encode_boxes, generate_anchors,
                                           label_anchors)
from thor_tracker_node.train import DATA_SEED_TAG, STORED

if TYPE_CHECKING:
    import torch

LOC_WEIGHT = 1.2  # pysot's SiamRPN loss weight of the regression term
SMOOTH_L1_BETA = 1.0 / 9.0


def warp_search(stored: np.ndarray, shift: np.ndarray, scale: float) -> np.ndarray:
    """The INSTANCE_SIZE crop of a stored (STORED px, target-centred) search crop, zoomed by ``scale``
    about its centre and moved so the target centre lands ``shift`` (x, y) px from the output centre."""
    import cv2
    c_in, c_out = (STORED - 1) / 2.0, (INSTANCE_SIZE - 1) / 2.0  # pixel-index centres
    mat = np.array([[scale, 0.0, c_out + shift[0] - scale * c_in],
                    [0.0, scale, c_out + shift[1] - scale * c_in]])
    pad = tuple(float(c) for c in stored.reshape(-1, 3).mean(axis=0))
    return cv2.warpAffine(stored, mat, (INSTANCE_SIZE, INSTANCE_SIZE), flags=cv2.INTER_LINEAR,
                          borderMode=cv2.BORDER_CONSTANT, borderValue=pad)


def rpn_loss(cls_logits: torch.Tensor, deltas: torch.Tensor, labels: np.ndarray, targets: np.ndarray
             ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """cls_logits (B, k, 2, s, s), deltas (B, k, 4, s, s), labels (B, K), targets (B, K, 4) with
    K = k s s in :func:`generate_anchors`' order -> (total, classification, regression) losses."""
    import torch
    import torch.nn.functional as F
    b = cls_logits.shape[0]
    logp = F.log_softmax(cls_logits.permute(0, 1, 3, 4, 2).reshape(b, -1, 2), dim=-1)
    lab = torch.from_numpy(labels)
    pos, neg = lab == 1, lab == 0
    cls = 0.5 * (-logp[..., 0][neg].mean())
    if pos.any():
        cls = cls + 0.5 * (-logp[..., 1][pos].mean())
        pred = deltas.permute(0, 1, 3, 4, 2).reshape(b, -1, 4)[pos]
        tgt = torch.from_numpy(targets).float()[pos]
        loc = F.smooth_l1_loss(pred, tgt, beta=SMOOTH_L1_BETA, reduction="sum") / pos.sum()
    else:
        loc = deltas.sum() * 0.0
    return cls + LOC_WEIGHT * loc, cls, loc


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m thor_tracker_node.train_rpn",
                                     description="Train the small SiamRPN on rendered crops.")
    parser.add_argument("--minutes", type=float, default=12.0, help="training wall-time budget")
    parser.add_argument("--max-steps", type=int, default=100000)
    parser.add_argument("--instances", type=int, default=1200)
    parser.add_argument("--views", type=int, default=4)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--batch", type=int, default=32)
    parser.add_argument("--lr", type=float, default=2e-3)
    parser.add_argument("--backbone-lr-scale", type=float, default=0.2)
    parser.add_argument("--shift", type=int, default=16, help="max target displacement, search-crop px")
    parser.add_argument("--scale-jitter", type=float, default=1.15)
    parser.add_argument("--init-backbone", type=str, default=str(SIAMFC_WEIGHTS),
                        help='SiamFC weights to start the backbone from; "" = random')
    parser.add_argument("--out", type=Path, default=DEFAULT_RPN_WEIGHTS)
    args = parser.parse_args(argv)
    if args.minutes <= 0 or args.batch < 1 or args.instances < 1 or args.views < 2:
        parser.error("--minutes must be > 0, --batch and --instances >= 1, --views >= 2")
    if not 1.0 <= args.scale_jitter < 2.0:
        parser.error("--scale-jitter must be in [1, 2)")
    if not 0 <= args.shift <= 32:
        parser.error("--shift must be in [0, 32] px")

    import torch
    from tqdm import tqdm

    from thor_tracker_node.siamrpn_net import SiamRPNNet
    from thor_tracker_node.train import render_instances
    torch.set_num_threads(1)
    torch.manual_seed(args.seed)
    net = SiamRPNNet()
    if args.init_backbone:
        state = torch.load(args.init_backbone, map_location="cpu", weights_only=True)
        width = int(state.get("width", torch.tensor(24)).item())
        if width != net.width:
            raise SystemExit(f"--init-backbone {args.init_backbone} has width {width}, the SiamRPN {net.width}")
        net.features.load_state_dict({k[len("features."):]: v for k, v in state.items()
                                      if k.startswith("features.")})
    t_start = time.time()
    ex, se, wh = render_instances(args.instances, args.views, args.seed, with_boxes=True)
    render_s = time.time() - t_start
    anchors = generate_anchors().reshape(-1, 4)
    rng = np.random.default_rng(args.seed)
    backbone = list(net.features.parameters())
    head = [p for n, p in net.named_parameters() if not n.startswith("features.")]
    opt = torch.optim.Adam([{"params": backbone, "scale": args.backbone_lr_scale},
                            {"params": head, "scale": 1.0}], lr=args.lr, weight_decay=1e-5)
    budget = args.minutes * 60.0
    t_train = time.time()
    history, cls_hist, loc_hist, pos_counts = [], [], [], []
    step = 0
    bar = tqdm(total=int(budget), desc="train (s)", unit="s")
    n = len(ex)
    net.train()
    while step < args.max_steps and time.time() - t_train < budget:
        frac = (time.time() - t_train) / budget
        for group in opt.param_groups:
            group["lr"] = group["scale"] * args.lr * 0.5 * (1 + math.cos(math.pi * min(frac, 1.0)))
        inst = rng.integers(0, n // args.views, args.batch)
        iz = inst * args.views + rng.integers(0, args.views, args.batch)
        ix = inst * args.views + rng.integers(0, args.views, args.batch)
        shift = rng.uniform(-args.shift, args.shift, (args.batch, 2))
        scale = np.exp(rng.uniform(-np.log(args.scale_jitter), np.log(args.scale_jitter), args.batch))
        xs = np.stack([warp_search(se[i], s, f) for i, s, f in zip(ix, shift, scale)])
        z = torch.from_numpy(ex[iz]).permute(0, 3, 1, 2).float()
        x = torch.from_numpy(xs).permute(0, 3, 1, 2).float()
        flip = rng.random(args.batch) < 0.5
        ft = torch.from_numpy(flip)
        z[ft] = z[ft].flip(-1)
        x[ft] = x[ft].flip(-1)
        shift[flip, 0] *= -1
        gain = torch.from_numpy(rng.uniform(0.7, 1.3, (args.batch, 1, 1, 1))).float()
        z = (z * gain).clamp(0, 255)
        x = (x * gain).clamp(0, 255)
        # Target boxes (cx, cy, w, h) relative to the search-crop centre.
        boxes = np.concatenate([shift, wh[ix] * scale[:, None]], axis=1)
        labels, _ = label_anchors(anchors, boxes, rng)
        targets = encode_boxes(boxes[:, None, :], anchors[None])
        cls_logits, deltas = net(x, z)
        loss, cls, loc = rpn_loss(cls_logits, deltas, labels, targets)
        opt.zero_grad()
        loss.backward()
        opt.step()
        step += 1
        history.append(loss.item())
        cls_hist.append(cls.item())
        loc_hist.append(loc.item())
        pos_counts.append(int((labels == 1).sum()))
        bar.n = int(time.time() - t_train)
        bar.set_postfix(step=step, loss=f"{np.mean(history[-50:]):.4f}")
        bar.refresh()
    bar.close()
    train_s = time.time() - t_train
    args.out.parent.mkdir(parents=True, exist_ok=True)
    state = {k: v for k, v in net.state_dict().items()}
    state["width"] = torch.tensor(net.width)
    state["n_anchors"] = torch.tensor(net.n_anchors)
    torch.save(state, args.out)

    def every_100(h: list[float]) -> list[float]:
        return [round(float(np.mean(h[i:i + 100])), 4) for i in range(0, len(h), 100)]

    manifest = {
        "weights": args.out.name,
        "sha256": hashlib.sha256(args.out.read_bytes()).hexdigest(),
        "command": "nice -n 10 python -m thor_tracker_node.train_rpn "
                   + " ".join(sys.argv[1:] if argv is None else argv),
        "data": {"generator": "thor_tracker_node.train.render_instances (with_boxes=True)",
                 "rng": f"numpy default_rng([{DATA_SEED_TAG}, {args.seed}])",
                 "instances": args.instances, "views_per_instance": args.views,
                 "render_sizes": [128, 256], "render_seconds": round(render_s, 1),
                 "augmentation": {"shift_px": args.shift, "scale": [round(1 / args.scale_jitter, 4),
                                                                    args.scale_jitter],
                                  "horizontal_flip": 0.5, "gain": [0.7, 1.3]},
                 "note": "benchmark sequences use default_rng([kind index, seed]): disjoint streams"},
        "model": {"backbone": "SiamFC's: conv5x5/2-pool-conv3-conv3-conv3, no padding",
                  "head": "depth-wise cross-correlation RPN, cls and loc branches (3x3 adjust, 1x1 head)",
                  "width": net.width, "parameters": int(sum(p.numel() for p in net.parameters())),
                  "anchors": {"ratios_h_over_w": list(ANCHOR_RATIOS), "scale": ANCHOR_SCALE,
                              "side_px": TOTAL_STRIDE * ANCHOR_SCALE},
                  "exemplar": EXEMPLAR_SIZE, "instance": INSTANCE_SIZE, "total_stride": TOTAL_STRIDE,
                  "backbone_init": Path(args.init_backbone).name if args.init_backbone else "random"},
        "labels": {"positive_iou": 0.6, "negative_iou": 0.3, "sampled": 64, "max_positive": 16},
        "training": {"steps": step, "batch": args.batch, "lr": args.lr,
                     "backbone_lr_scale": args.backbone_lr_scale, "schedule": "cosine",
                     "loss": f"balanced cross-entropy + {LOC_WEIGHT} smooth-L1 (beta 1/9)",
                     "threads": 1, "train_seconds": round(train_s, 1),
                     "mean_positives_per_pair": round(float(np.mean(pos_counts)) / args.batch, 2)
                     if pos_counts else None,
                     "loss_every_100_steps": every_100(history),
                     "cls_loss_every_100_steps": every_100(cls_hist),
                     "loc_loss_every_100_steps": every_100(loc_hist)},
    }
    path = args.out.with_name(args.out.stem + "_manifest.json")
    path.write_text(json.dumps(manifest, indent=2) + "\n")
    print(f"saved {args.out} and {path.name} after {step} steps; "
          f"loss {np.mean(history[-100:]):.4f}" if history else f"saved {args.out} untrained")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
