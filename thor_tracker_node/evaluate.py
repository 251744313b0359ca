"""Evaluate base trackers vs THOR (dynamic, ensemble) and THOR's ablations on the benchmark set.

Writes, under --out (default runs/thor/eval): ``results.md`` (a table like the
thesis's Table 4.1: AUC, precision at 20 px and FPS, overall and on the
sequences with appearance change), ``results.json`` (per sequence) and
``success.png`` (success curves).

Usage: python -m thor_tracker_node.evaluate [--seeds 0] [--frames 300] [--size 256] [--quick]
"""
from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from thor_tracker_node import metrics
from thor_tracker_node.sequences import KINDS, ROOT, Sequence, load_or_generate
from thor_tracker_node.thor import Thor, ThorConfig

# Chosen on tuning seed 100 (a small grid over l and the IoU threshold), never on the
# evaluation seeds: dynamic l = 0.5, ensemble l = 0.4, th_IoU = 0.8 for both bases.
THOR_DEFAULTS = {
    base: {"dynamic": ThorConfig(lower_bound_type="dynamic", lower_bound=0.5),
           "ensemble": ThorConfig(lower_bound_type="ensemble", lower_bound=0.4)}
    for base in ("SiamFC", "NCC")
}


def make_base(name: str):
    from thor_tracker_node.base_trackers import NCCTracker, SiamFCTracker
    return SiamFCTracker() if name == "SiamFC" else NCCTracker()


def variants(ablations: bool) -> list[tuple[str, str, str, ThorConfig | None]]:
    """(label, base, lower bound column, THOR config or None for the plain base)."""
    out = []
    for base in ("SiamFC", "NCC"):
        dyn, ens = THOR_DEFAULTS[base]["dynamic"], THOR_DEFAULTS[base]["ensemble"]
        out += [(base, base, "–", None), (f"THOR-{base}", base, "dynamic", dyn),
                (f"THOR-{base}", base, "ensemble", ens)]
        if ablations and base == "SiamFC":
            out += [(f"THOR-{base} no modulation", base, "dynamic", replace(dyn, modulation=False)),
                    (f"THOR-{base} no STM", base, "dynamic", replace(dyn, k_st=0)),
                    (f"THOR-{base} no masking", base, "dynamic", replace(dyn, masking=False)),
                    (f"THOR-{base} static bound", base, "static",
                     replace(dyn, lower_bound_type="static"))]
    return out


def run_sequence(tracker, seq: Sequence) -> tuple[np.ndarray, float, dict]:
    """Boxes of every frame (frame 0: the initial box), tracking seconds, memory statistics."""
    boxes = np.empty_like(seq.boxes)
    boxes[0] = seq.boxes[0]
    t0 = time.perf_counter()
    tracker.start(seq.frames[0], seq.boxes[0])
    stats = {"ltm_frames": 0}
    for i in range(1, len(seq)):
        out = tracker.track(seq.frames[i])
        if isinstance(tracker, Thor):
            boxes[i] = out.box
            stats["ltm_frames"] += out.memory == "ltm"
        else:
            boxes[i] = out[0]
    seconds = time.perf_counter() - t0
    if isinstance(tracker, Thor):
        stats.update(ltm_updates=tracker.ltm_updates, final_det=tracker.ltm.determinant,
                     ltm_size=len(tracker.ltm))
    return boxes, seconds, stats


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m thor_tracker_node.evaluate", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0])
    parser.add_argument("--kinds", nargs="+", default=list(KINDS), choices=KINDS)
    parser.add_argument("--frames", type=int, default=300)
    parser.add_argument("--size", type=int, default=256, help="render width = height (px)")
    parser.add_argument("--no-ablations", action="store_true")
    parser.add_argument("--out", type=Path, default=ROOT / "runs" / "thor" / "eval")
    args = parser.parse_args(argv)

    import torch
    from tqdm import tqdm
    torch.set_num_threads(1)
    seqs = [load_or_generate(k, s, args.frames, args.size, args.size) for s in args.seeds
            for k in args.kinds]
    rows = []
    bases = {}
    for label, base_name, bound, cfg in tqdm(variants(not args.no_ablations), desc="trackers"):
        base = bases.setdefault(base_name, make_base(base_name))
        tracker = base if cfg is None else Thor(base, cfg)
        per_seq = {}
        total_s = 0.0
        for seq in seqs:
            boxes, seconds, stats = run_sequence(tracker, seq)
            total_s += seconds
            per_seq[seq.name] = {"kind": seq.kind, "auc": metrics.auc(boxes, seq.boxes),
                                 "precision": metrics.precision(boxes, seq.boxes),
                                 "success_curve": metrics.success_curve(boxes, seq.boxes).tolist(),
                                 "fps": (len(seq) - 1) / seconds, **stats}
        n_frames = sum(len(s) - 1 for s in seqs)
        rows.append({"tracker": label, "base": base_name, "bound": bound, "per_sequence": per_seq,
                     "fps": n_frames / total_s})
    summarize(rows, args)
    return 0


def summarize(rows: list[dict], args) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    args.out.mkdir(parents=True, exist_ok=True)
    base_fps = {r["base"]: r["fps"] for r in rows if r["bound"] == "–"}
    lines = [f"Rendered sequences: kinds {', '.join(args.kinds)}; seeds {args.seeds}; "
             f"{args.frames} frames each at {args.size}x{args.size} px. "
             "AUC: area under the success curve (21 IoU thresholds); precision at 20 px; "
             "FPS: tracking only (no rendering), one CPU thread.", "",
             "| Tracker | Lower bound | AUC ↑ | Precision ↑ | AUC (appearance change) ↑ | FPS ↑ | FPS / base |",
             "|---|---|---|---|---|---|---|"]
    for r in rows:
        seqs = r["per_sequence"].values()
        a = np.mean([s["auc"] for s in seqs])
        p = np.mean([s["precision"] for s in seqs])
        change = np.mean([s["auc"] for s in seqs if s["kind"] != "fast"])
        r.update(auc=float(a), precision=float(p), auc_appearance=float(change))
        lines.append(f"| {r['tracker']} | {r['bound']} | {a:.4f} | {p:.4f} | {change:.4f} | "
                     f"{r['fps']:.0f} | {r['fps'] / base_fps[r['base']]:.2f} |")
    kinds = list(dict.fromkeys(s["kind"] for s in rows[0]["per_sequence"].values()))
    lines += ["", "AUC per sequence kind:", "",
              "| Tracker | Lower bound | " + " | ".join(kinds) + " |",
              "|---|---|" + "---|" * len(kinds)]
    for r in rows:
        vals = [np.mean([s["auc"] for s in r["per_sequence"].values() if s["kind"] == k]) for k in kinds]
        lines.append(f"| {r['tracker']} | {r['bound']} | " + " | ".join(f"{v:.3f}" for v in vals) + " |")
    text = "\n".join(lines) + "\n"
    (args.out / "results.md").write_text(text)
    (args.out / "results.json").write_text(json.dumps(rows, indent=1) + "\n")
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5))
    for ax, base in zip(axes, ("SiamFC", "NCC")):
        for r in rows:
            if r["base"] != base:
                continue
            curve = np.mean([s["success_curve"] for s in r["per_sequence"].values()], axis=0)
            label = f"{r['tracker']} ({r['bound']}) [{r['auc']:.3f}]"
            ax.plot(metrics.IOU_THRESHOLDS, curve, label=label, ls="-" if "no " not in r["tracker"]
                    and "static" not in r["tracker"] else "--")
        ax.set(title=f"Success plot, base {base}", xlabel="overlap threshold", ylabel="success rate",
               xlim=(0, 1), ylim=(0, 1))
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(args.out / "success.png", dpi=110)
    print(text)
    print(f"wrote {args.out / 'results.md'}, {args.out / 'success.png'}")


if __name__ == "__main__":
    raise SystemExit(main())
