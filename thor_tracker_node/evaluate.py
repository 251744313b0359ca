"""Benchmark THOR against its base trackers on the rendered sequences, tune it, and report.

Three subcommands (``python -m thor_tracker_node.evaluate <cmd> --help``):

- ``tune --base SiamFC``: a small grid over l (per lower-bound type) and then
  th_IoU on the *tuning* seeds (default 100, 101), scored by mean AUC; writes
  ``tuning_<base>.json``. :data:`THOR_DEFAULTS` holds its winners (a unit test
  checks that they agree).
- ``run --base SiamFC``: the base and THOR (dynamic, ensemble) on the
  *evaluation* seeds (default 0-9) of every sequence kind. The trackers take
  turns sequence by sequence, so the FPS ratio to the base is measured under
  the same machine load. Writes ``eval_<base>.json``: per sequence AUC,
  precision@20 px, mean precision over 0-50 px, tracking time, and THOR's
  memory statistics (LTM box used, memory sizes, bound rejections); per kind
  the mean |G_norm|, memory sizes and memory used over time.
- ``rerun --base SiamFC``: section 4.2.1's proof of concept (Fig. 4.3): each
  sequence is tracked 5 times, each run starting with the previous run's final
  LTM; writes ``rerun_<base>.json`` and ``rerun.png`` (|G_norm| over time per
  run, final |G_norm| and AUC per run).
- ``report``: reads the ``eval_*.json`` there are and writes ``results.md``
  (means with 95 % bootstrap intervals over sequences, per kind and overall,
  and THOR minus its base as paired differences), ``success.png`` and
  ``gram_determinant.png`` (Fig. 4.3-like: |G_norm| and memory sizes over time).

The per-kind interval resamples that kind's sequences; the overall interval
resamples sequences within each kind (stratified), because the set of kinds is
fixed by design and only the seeds are random.
"""
from __future__ import annotations

import argparse
import json
import os
import time
from dataclasses import asdict, replace
from pathlib import Path
from collections.abc import Iterable
from typing import TYPE_CHECKING

import numpy as np

from thor_tracker_node import metrics
from thor_tracker_node.sequences import KINDS, LONG_TERM_KINDS, Sequence, load_or_generate
from thor_tracker_node.thor import Thor, ThorConfig

if TYPE_CHECKING:
    from thor_tracker_node.base_trackers import SiameseTracker

RESULTS = Path(__file__).resolve().parent / "results"
BASES = ("SiamFC", "NCC", "SiamRPN")
EVAL_SEEDS = tuple(range(10))
TUNING_SEEDS = (100, 101)
FRAMES = 120
SIZE = 256
BOOTSTRAP = 10000

# The winners of `tune` on the tuning seeds (results/tuning_<base>.json), never on evaluation
# seeds. Eq. 4.5 as published keeps gamma >= 2/(K_st + 1) = 0.5 for a full STM of similar
# templates, so the dynamic bound's l is searched near 1, not near 0.5.
TUNED_ON = {"SiamFC": "SiamFC", "NCC": "NCC", "SiamRPN": "SiamRPN"}
THOR_DEFAULTS = {
    "SiamFC": {"dynamic": ThorConfig(lower_bound_type="dynamic", lower_bound=0.7, iou_threshold=0.9),
               "ensemble": ThorConfig(lower_bound_type="ensemble", lower_bound=0.4, iou_threshold=0.6)},
    "NCC": {"dynamic": ThorConfig(lower_bound_type="dynamic", lower_bound=1.2, iou_threshold=0.6),
            "ensemble": ThorConfig(lower_bound_type="ensemble", lower_bound=0.6, iou_threshold=0.8)},
    "SiamRPN": {"dynamic": ThorConfig(lower_bound_type="dynamic", lower_bound=1.2, iou_threshold=0.8),
                "ensemble": ThorConfig(lower_bound_type="ensemble", lower_bound=0.2, iou_threshold=0.8)},
}
TUNE_ELL = {"dynamic": (0.7, 0.95, 1.2), "ensemble": (0.2, 0.4, 0.6)}
TUNE_IOU = (0.6, 0.8, 0.9)


def make_base(name: str) -> SiameseTracker:
    from thor_tracker_node.base_trackers import NCCTracker, SiamFCTracker, SiamRPNTracker
    if name not in BASES:
        raise ValueError(f"base must be one of {BASES}, got {name!r}")
    return {"SiamFC": SiamFCTracker, "NCC": NCCTracker, "SiamRPN": SiamRPNTracker}[name]()


def run_sequence(tracker: SiameseTracker | Thor, seq: Sequence) -> tuple[np.ndarray, float, dict]:
    """Boxes of every frame (frame 0: the initial box), tracking seconds, and for THOR its per-frame
    memory trace: LTM box used, STM and LTM sizes, |G_norm|."""
    n = len(seq)
    boxes = np.empty_like(seq.boxes)
    boxes[0] = seq.boxes[0]
    trace = {"ltm_used": np.zeros(n, bool), "stm_size": np.zeros(n), "ltm_size": np.ones(n),
             "gram_det": np.ones(n)}
    is_thor = isinstance(tracker, Thor)
    t0 = time.perf_counter()
    tracker.start(seq.frames[0], seq.boxes[0])
    outs = []
    for i in range(1, n):
        out = tracker.track(seq.frames[i])
        boxes[i] = out.box if is_thor else out[0]
        outs.append(out)
    seconds = time.perf_counter() - t0
    if is_thor:
        trace["stm_size"][0] = 1
        for i, out in enumerate(outs, start=1):
            trace["ltm_used"][i] = out.memory == "ltm"
            trace["stm_size"][i], trace["ltm_size"][i] = out.stm_size, out.ltm_size
            trace["gram_det"][i] = out.gram_determinant
        trace["counts"] = dict(tracker.ltm.counts)
    return boxes, seconds, trace


def score(boxes: np.ndarray, seq: Sequence) -> dict:
    return {"auc": metrics.auc(boxes, seq.boxes), "precision20": metrics.precision(boxes, seq.boxes),
            "mean_precision": metrics.mean_precision(boxes, seq.boxes)}


def load_sequences(seeds: Iterable[int], kinds: Iterable[str], frames: int, size: int) -> list[Sequence]:
    return [load_or_generate(k, s, frames, size, size) for k in kinds for s in seeds]


# --- tune ----------------------------------------------------------------------------------
def tune(args: argparse.Namespace) -> dict:
    seqs = load_sequences(args.seeds, args.kinds, args.frames, args.size)
    base = make_base(args.base)

    def mean_auc(cfg: ThorConfig) -> float:
        tracker = Thor(base, cfg)
        return float(np.mean([metrics.auc(run_sequence(tracker, s)[0], s.boxes) for s in seqs]))

    path = args.out / f"tuning_{args.base}.json"
    previous = json.loads(path.read_text()) if path.is_file() else None
    keep = previous is not None and (previous["seeds"], previous["kinds"], previous["frames"]) == \
        (list(args.seeds), list(args.kinds), args.frames)
    # Bounds not tuned in this call keep their trials from an earlier call on the same sequences.
    trials = [t for t in previous["trials"] if t["bound"] not in args.bounds] if keep else []
    best = {b: v for b, v in previous["best"].items() if b not in args.bounds} if keep else {}
    for bound in args.bounds:
        ells = TUNE_ELL[bound]
        for ell in ells:
            cfg = ThorConfig(lower_bound_type=bound, lower_bound=ell, iou_threshold=0.8)
            trials.append({"bound": bound, "lower_bound": ell, "iou_threshold": 0.8, "auc": mean_auc(cfg)})
            print(trials[-1], flush=True)
        stage1 = max((t for t in trials if t["bound"] == bound), key=lambda t: t["auc"])
        for th in TUNE_IOU:
            if th == 0.8:
                continue
            cfg = ThorConfig(lower_bound_type=bound, lower_bound=stage1["lower_bound"], iou_threshold=th)
            trials.append({"bound": bound, "lower_bound": stage1["lower_bound"], "iou_threshold": th,
                           "auc": mean_auc(cfg)})
            print(trials[-1], flush=True)
        best[bound] = max((t for t in trials if t["bound"] == bound), key=lambda t: t["auc"])
    out = {"base": args.base, "seeds": list(args.seeds), "kinds": list(args.kinds),
           "frames": args.frames, "size": args.size, "objective": "mean AUC over the tuning sequences",
           "grid": {"lower_bound": TUNE_ELL, "iou_threshold": list(TUNE_IOU),
                    "procedure": "l at th_IoU 0.8 first, then th_IoU at the best l"},
           "trials": trials, "best": best, "load_average": list(os.getloadavg())}
    if keep and "notes" in previous:
        out["notes"] = previous["notes"]
    args.out.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(out, indent=1) + "\n")
    return out


# --- run -----------------------------------------------------------------------------------
def trackers_for(base_name: str, ablations: bool) -> list[tuple[str, ThorConfig | None]]:
    dyn, ens = THOR_DEFAULTS[base_name]["dynamic"], THOR_DEFAULTS[base_name]["ensemble"]
    out = [(base_name, None), (f"THOR-{base_name} dynamic", dyn), (f"THOR-{base_name} ensemble", ens)]
    if ablations:
        out += [(f"THOR-{base_name} dynamic, no modulation", replace(dyn, modulation=False)),
                (f"THOR-{base_name} dynamic, no STM", replace(dyn, k_st=0)),
                (f"THOR-{base_name} dynamic, no masking", replace(dyn, masking=False)),
                (f"THOR-{base_name} static bound", replace(dyn, lower_bound_type="static"))]
    return out


def run(args: argparse.Namespace) -> dict:
    seqs = load_sequences(args.seeds, args.kinds, args.frames, args.size)
    base = make_base(args.base)
    labels = trackers_for(args.base, args.ablations)
    trackers = {label: base if cfg is None else Thor(base, cfg) for label, cfg in labels}
    rows = {label: {"config": None if cfg is None else asdict(cfg), "seconds": 0.0, "frames": 0,
                    "per_sequence": {}, "curves": {}, "traces": {}} for label, cfg in labels}
    for j, seq in enumerate(seqs):
        # Alternate the order so neither tracker always runs first on a warm cache.
        order = list(trackers) if j % 2 == 0 else list(reversed(trackers))
        for label in order:
            boxes, seconds, trace = run_sequence(trackers[label], seq)
            row = rows[label]
            row["seconds"] += seconds
            row["frames"] += len(seq) - 1
            entry = {"kind": seq.kind, "seed": seq.seed, **score(boxes, seq), "seconds": seconds}
            if "counts" in trace:
                entry.update(ltm_box_frames=int(trace["ltm_used"].sum()),
                             mean_stm_size=float(trace["stm_size"].mean()),
                             mean_ltm_size=float(trace["ltm_size"].mean()),
                             final_ltm_size=int(trace["ltm_size"][-1]),
                             final_gram_det=float(trace["gram_det"][-1]), **trace["counts"])
                row["traces"].setdefault(seq.kind, []).append(
                    {k: trace[k].astype(float).tolist() for k in ("ltm_used", "stm_size", "ltm_size",
                                                                   "gram_det")})
            row["per_sequence"][seq.name] = entry
            row["curves"].setdefault(seq.kind, []).append(metrics.success_curve(boxes, seq.boxes).tolist())
        print(f"{j + 1}/{len(seqs)} {seq.name}: " + ", ".join(
            f"{lab} {rows[lab]['per_sequence'][seq.name]['auc']:.3f}" for lab in trackers), flush=True)
    for row in rows.values():
        row["fps"] = row["frames"] / row["seconds"]
        # Per-kind means over sequences, to keep the committed file small.
        row["n_per_kind"] = {k: len(v) for k, v in row["curves"].items()}
        row["curves"] = {k: np.mean(v, axis=0).round(4).tolist() for k, v in row["curves"].items()}
        row["traces"] = {k: {name: np.mean([t[name] for t in v], axis=0).round(5).tolist()
                             for name in v[0]} for k, v in row["traces"].items()}
    out = {"base": args.base, "seeds": list(args.seeds), "kinds": list(args.kinds), "frames": args.frames,
           "size": args.size, "threads": 1, "load_average": list(os.getloadavg()), "trackers": rows}
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / f"eval_{args.base}{args.part}.json").write_text(json.dumps(out, indent=1) + "\n")
    return out


def merge_parts(parts: list[dict]) -> dict:
    """One evaluation from runs over disjoint seed sets (``run --part``) of one base."""
    if len(parts) == 1:
        return parts[0]
    # The highest 1-minute load average over the parts: the figure the FPS caveat needs.
    out = {**parts[0], "seeds": sorted(s for p in parts for s in p["seeds"]),
           "load_average": max((p["load_average"] for p in parts), key=lambda la: la[0]), "trackers": {}}
    for label in parts[0]["trackers"]:
        rows = [p["trackers"][label] for p in parts]
        merged = {"config": rows[0]["config"], "seconds": sum(r["seconds"] for r in rows),
                  "frames": sum(r["frames"] for r in rows), "per_sequence": {}, "curves": {},
                  "traces": {}, "n_per_kind": {}}
        for r in rows:
            merged["per_sequence"].update(r["per_sequence"])
        merged["fps"] = merged["frames"] / merged["seconds"]
        for k in rows[0]["curves"]:
            n = np.array([r["n_per_kind"][k] for r in rows], float)
            merged["n_per_kind"][k] = int(n.sum())
            merged["curves"][k] = (np.tensordot(n, [r["curves"][k] for r in rows], 1) / n.sum()).tolist()
            if rows[0]["traces"]:
                merged["traces"][k] = {name: (np.tensordot(n, [r["traces"][k][name] for r in rows], 1)
                                              / n.sum()).tolist() for name in rows[0]["traces"][k]}
        out["trackers"][label] = merged
    return out


# --- rerun (section 4.2.1, Fig. 4.3) --------------------------------------------------------
def rerun(args: argparse.Namespace) -> dict:
    """Track each sequence ``--runs`` times, every run starting with the previous run's final LTM."""
    seqs = load_sequences(args.seeds, args.kinds, args.frames, args.size)
    cfg = THOR_DEFAULTS[args.base][args.bound]
    tracker = Thor(make_base(args.base), cfg)
    runs = [{"auc": [], "final_gram_det": [], "gram_det": []} for _ in range(args.runs)]
    for seq in seqs:
        saved = None
        for r in range(args.runs):
            tracker.start(seq.frames[0], seq.boxes[0], long_term=saved)
            boxes, dets = [seq.boxes[0]], [tracker.ltm.determinant]
            for frame in seq.frames[1:]:
                out = tracker.track(frame)
                boxes.append(out.box)
                dets.append(out.gram_determinant)
            saved = list(tracker.ltm.templates[1:])
            runs[r]["auc"].append(metrics.auc(np.array(boxes), seq.boxes))
            runs[r]["final_gram_det"].append(float(dets[-1]))
            runs[r]["gram_det"].append(dets)
        print(seq.name, [round(runs[r]["auc"][-1], 3) for r in range(args.runs)],
              [f"{runs[r]['final_gram_det'][-1]:.3g}" for r in range(args.runs)], flush=True)
    summary = [{"run": r + 1, "mean_auc": float(np.mean(x["auc"])),
                "mean_final_gram_det": float(np.mean(x["final_gram_det"])),
                "median_final_gram_det": float(np.median(x["final_gram_det"])),
                "mean_gram_det_over_time": np.mean(x["gram_det"], axis=0).round(6).tolist(),
                "per_sequence_auc": np.round(x["auc"], 4).tolist(),
                "per_sequence_final_gram_det": [float(f"{v:.4g}") for v in x["final_gram_det"]]}
               for r, x in enumerate(runs)]
    out = {"base": args.base, "bound": args.bound, "config": asdict(cfg),
           "sequences": [s.name for s in seqs], "frames": args.frames, "runs": summary}
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / f"rerun_{args.base}.json").write_text(json.dumps(out, indent=1) + "\n")
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4))
    for x in summary:
        a.plot(x["mean_gram_det_over_time"], label=f"R{x['run']}")
    a.set(title=f"THOR-{args.base} ({args.bound}): mean |G_norm| over {len(seqs)} sequences",
          xlabel="frame", yscale="log")
    a.legend()
    r = [x["run"] for x in summary]
    b.plot(r, [x["median_final_gram_det"] for x in summary], "o-", label="median final |G_norm|")
    b.set(xlabel="run", ylabel="|G_norm| at the end", yscale="log", xticks=r)
    b2 = b.twinx()
    b2.plot(r, [x["mean_auc"] for x in summary], "s--", color="C1", label="mean AUC")
    b2.set(ylabel="AUC")
    b.legend(loc="upper left")
    b2.legend(loc="lower right")
    for ax in (a, b):
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(args.out / "rerun.png", dpi=90)
    plt.close(fig)
    return out


# --- report --------------------------------------------------------------------------------
def bootstrap_mean(values: np.ndarray, groups: np.ndarray, rng: np.random.Generator,
                   n: int = BOOTSTRAP) -> tuple[float, float, float]:
    """Mean and 95 % percentile interval; resampling within each group (stratified)."""
    values = np.asarray(values, float)
    means = np.zeros(n)
    for g in np.unique(groups):
        v = values[groups == g]
        idx = rng.integers(0, len(v), (n, len(v)))
        means += v[idx].sum(axis=1)
    means /= len(values)
    lo, hi = np.percentile(means, [2.5, 97.5])
    return float(values.mean()), float(lo), float(hi)


def summarize(evals: list[dict]) -> dict:
    """Per base, tracker, metric and kind ('all' too): mean and interval; THOR minus base: paired."""
    rng = np.random.default_rng(0)
    summary = {}
    for ev in evals:
        base = ev["base"]
        names = list(ev["trackers"][base]["per_sequence"])
        kinds = np.array([ev["trackers"][base]["per_sequence"][s]["kind"] for s in names])
        per = {}
        for label, row in ev["trackers"].items():
            entry = {"fps": row["fps"], "fps_ratio": row["fps"] / ev["trackers"][base]["fps"]}
            for m in ("auc", "precision20", "mean_precision"):
                v = np.array([row["per_sequence"][s][m] for s in names])
                b = np.array([ev["trackers"][base]["per_sequence"][s][m] for s in names])
                entry[m] = {"all": bootstrap_mean(v, kinds, rng)}
                for k in dict.fromkeys(kinds):
                    entry[m][k] = bootstrap_mean(v[kinds == k], kinds[kinds == k], rng)
                if label != base:
                    d = v - b
                    entry[m + "_gain"] = {"all": bootstrap_mean(d, kinds, rng)}
                    for k in dict.fromkeys(kinds):
                        entry[m + "_gain"][k] = bootstrap_mean(d[kinds == k], kinds[kinds == k], rng)
            if row["config"] is not None:
                ps = [row["per_sequence"][s] for s in names]
                frames = sum(ev["frames"] - 1 for _ in ps)
                entry["memory"] = {
                    "ltm_box_frames": int(sum(p["ltm_box_frames"] for p in ps)), "frames": frames,
                    "mean_stm_size": float(np.mean([p["mean_stm_size"] for p in ps])),
                    "mean_ltm_size": float(np.mean([p["mean_ltm_size"] for p in ps])),
                    "final_ltm_size": float(np.mean([p["final_ltm_size"] for p in ps])),
                    "offered": int(sum(p["offered"] for p in ps)),
                    "bound_rejected": int(sum(p["bound_rejected"] for p in ps)),
                    "stored": int(sum(p["stored"] for p in ps)),
                    "mean_final_gram_det": float(np.mean([p["final_gram_det"] for p in ps])),
                    "ltm_box_frames_long_term_kinds": int(sum(
                        p["ltm_box_frames"] for p in ps if p["kind"] in LONG_TERM_KINDS))}
            per[label] = entry
        summary[base] = {"kinds": list(dict.fromkeys(kinds)), "n_sequences": len(names),
                         "seeds": ev["seeds"], "frames": ev["frames"], "size": ev["size"],
                         "load_average": ev["load_average"], "trackers": per}
    return summary


def _ci(t: tuple[float, float, float], signed: bool = False) -> str:
    m, lo, hi = t
    f = "{:+.3f}" if signed else "{:.3f}"
    return f"{f.format(m)} [{f.format(lo)}, {f.format(hi)}]"


def report(args: argparse.Namespace) -> str:
    evals = [merge_parts([json.loads(p.read_text()) for p in sorted(args.out.glob(f"eval_{b}*.json"))])
             for b in BASES if any(args.out.glob(f"eval_{b}*.json"))]
    if not evals:
        raise SystemExit(f"no eval_<base>.json under {args.out}: run `evaluate run` first")
    summary = summarize(evals)
    lines = ["# THOR benchmark (generated by `python -m thor_tracker_node.evaluate report`)", ""]
    for base, s in summary.items():
        lines += [f"## Base {base}", "",
                  f"{s['n_sequences']} sequences: kinds {', '.join(s['kinds'])}; evaluation seeds "
                  f"{s['seeds']}; {s['frames']} frames each at {s['size']}x{s['size']} px. Means over "
                  "sequences with 95 % bootstrap intervals (stratified by kind). AUC: area under the "
                  "success curve (21 IoU thresholds); P@20: precision at 20 px; P̄: mean of the 0-50 px "
                  "precision curve (the thesis's reading). FPS: tracking only, one CPU thread, trackers "
                  f"taking turns per sequence; 1-minute load average at the end {s['load_average'][0]:.1f} (2 cores).", "",
                  "| Tracker | AUC ↑ | P@20 ↑ | P̄ (0-50 px) ↑ | FPS | FPS / base |", "|---|---|---|---|---|---|"]
        for label, e in s["trackers"].items():
            lines.append(f"| {label} | {_ci(e['auc']['all'])} | {_ci(e['precision20']['all'])} | "
                         f"{_ci(e['mean_precision']['all'])} | {e['fps']:.0f} | {e['fps_ratio']:.2f} |")
        lines += ["", "THOR minus its base (paired over sequences), overall:", "",
                  "| Tracker | ΔAUC | ΔP@20 | ΔP̄ | interval excludes 0 (AUC) |", "|---|---|---|---|---|"]
        for label, e in s["trackers"].items():
            if "auc_gain" in e:
                g = e["auc_gain"]["all"]
                verdict = "yes, above" if g[1] > 0 else ("yes, below" if g[2] < 0 else "no")
                lines.append(f"| {label} | {_ci(g, True)} | {_ci(e['precision20_gain']['all'], True)} | "
                             f"{_ci(e['mean_precision_gain']['all'], True)} | {verdict} |")
        lines += ["", "AUC per kind (mean [95 % interval] over the kind's sequences):", "",
                  "| Tracker | " + " | ".join(s["kinds"]) + " |", "|---|" + "---|" * len(s["kinds"])]
        for label, e in s["trackers"].items():
            lines.append(f"| {label} | " + " | ".join(_ci(e["auc"][k]) for k in s["kinds"]) + " |")
        lines += ["", "ΔAUC per kind, THOR minus base:", "",
                  "| Tracker | " + " | ".join(s["kinds"]) + " |", "|---|" + "---|" * len(s["kinds"])]
        for label, e in s["trackers"].items():
            if "auc_gain" in e:
                lines.append(f"| {label} | " + " | ".join(_ci(e["auc_gain"][k], True) for k in s["kinds"])
                             + " |")
        lines += ["", "Memory at work (all evaluation frames after the first):", "",
                  "| Tracker | LTM box used (frames) | of which on long-term kinds | candidates offered "
                  "| rejected by the bound | stored in the LTM | mean STM size | mean LTM size | "
                  "final LTM size | mean final \\|G_norm\\| |", "|---|---|---|---|---|---|---|---|---|---|"]
        for label, e in s["trackers"].items():
            if "memory" in e:
                m = e["memory"]
                lines.append(f"| {label} | {m['ltm_box_frames']} / {m['frames']} | "
                             f"{m['ltm_box_frames_long_term_kinds']} | {m['offered']} | "
                             f"{m['bound_rejected']} | {m['stored']} | {m['mean_stm_size']:.2f} | "
                             f"{m['mean_ltm_size']:.2f} | {m['final_ltm_size']:.2f} | "
                             f"{m['mean_final_gram_det']:.3g} |")
        lines.append("")
    text = "\n".join(lines)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "results.md").write_text(text)
    (args.out / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
    plots(evals, args.out)
    print(text)
    return text


def plots(evals: list[dict], out: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, len(evals), figsize=(5.5 * len(evals), 4.5), squeeze=False)
    for ax, ev in zip(axes[0], evals):
        for label, row in ev["trackers"].items():
            curve = np.mean(list(row["curves"].values()), axis=0)
            ax.plot(metrics.IOU_THRESHOLDS, curve, label=f"{label} [{curve.mean():.3f}]")
        ax.set(title=f"Success plot, base {ev['base']}", xlabel="overlap threshold",
               ylabel="success rate", xlim=(0, 1), ylim=(0, 1))
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "success.png", dpi=100)
    plt.close(fig)
    # Fig. 4.3-like: |G_norm| of the LTM over time, and how full each memory is, per kind.
    fig, axes = plt.subplots(len(evals), 3, figsize=(15, 3.8 * len(evals)), squeeze=False)
    for row_axes, ev in zip(axes, evals):
        for label, row in ev["trackers"].items():
            if not row["traces"]:
                continue
            ls = "-" if "dynamic" in label else "--"
            for k, tr in row["traces"].items():
                t = np.arange(len(tr["gram_det"]))
                c = f"C{KINDS.index(k) % 10}"
                row_axes[0].plot(t, tr["gram_det"], ls, color=c, lw=1,
                                 label=k if "dynamic" in label else None)
                row_axes[1].plot(t, tr["ltm_size"], ls, color=c, lw=1)
                row_axes[2].plot(t, np.cumsum(tr["ltm_used"]), ls, color=c, lw=1)
        row_axes[0].set(title=f"THOR-{ev['base']}: |G_norm| of the LTM (— dynamic, -- ensemble)",
                        xlabel="frame", ylabel="mean over the kind's sequences", yscale="log")
        row_axes[1].set(title="templates in the LTM", xlabel="frame")
        row_axes[2].set(title="frames on the LTM's box (cumulative)", xlabel="frame")
        row_axes[0].legend(fontsize=7, ncol=2)
        for ax in row_axes:
            ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "gram_determinant.png", dpi=90)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m thor_tracker_node.evaluate", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="cmd", required=True)
    for name, seeds in (("tune", TUNING_SEEDS), ("run", EVAL_SEEDS), ("rerun", EVAL_SEEDS[:2])):
        p = sub.add_parser(name)
        p.add_argument("--base", choices=BASES, default="SiamFC")
        p.add_argument("--seeds", type=int, nargs="+", default=list(seeds))
        p.add_argument("--kinds", nargs="+", default=list(KINDS), choices=KINDS)
        p.add_argument("--frames", type=int, default=FRAMES)
        p.add_argument("--size", type=int, default=SIZE, help="render width = height (px)")
        p.add_argument("--out", type=Path, default=RESULTS)
        if name == "run":
            p.add_argument("--ablations", action="store_true", help="also THOR without its parts")
            p.add_argument("--part", default="", help="suffix of eval_<base><part>.json: split the seeds "
                           "over several calls; report merges the parts")
        if name == "tune":
            p.add_argument("--bounds", nargs="+", default=list(TUNE_ELL), choices=list(TUNE_ELL))
        if name == "rerun":
            p.add_argument("--bound", choices=("dynamic", "ensemble"), default="dynamic")
            p.add_argument("--runs", type=int, default=5)
    p = sub.add_parser("report")
    p.add_argument("--out", type=Path, default=RESULTS)
    args = parser.parse_args(argv)
    if args.cmd != "report":
        if set(args.seeds) & (set(EVAL_SEEDS) if args.cmd == "tune" else set(TUNING_SEEDS)):
            parser.error("tuning and evaluation seeds must stay disjoint")
        os.environ.setdefault("MUJOCO_GL", "egl")  # sequences not cached yet are rendered headless
        import torch
        torch.set_num_threads(1)
    {"tune": tune, "run": run, "rerun": rerun, "report": report}[args.cmd](args)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
