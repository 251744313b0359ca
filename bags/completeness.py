"""Whether a recording lost messages: the unique stamps of a stream and the largest gap between them.

A bag of the lockstep graph holds one ``/joint_states`` stamp per 1 ms physics step (the bridge's
resends repeat a stamp, hence unique), so a largest gap above 1 ms is a lost message::

    python -m bags.completeness runs/study/reach_gap_harsh [--csv out.csv]

prints, for every bag under the folder (``*/bag``, or the folder itself if it is a bag), the number of
joint-state stamps, the span they cover and the largest gap, and how many bags lost something.
"""
from __future__ import annotations

import argparse
import csv
from pathlib import Path

import numpy as np


def stamp_gaps(t: np.ndarray) -> tuple[np.ndarray, float | None]:
    """The unique stamps of ``t`` (s) and the largest gap between consecutive ones (s; None below two)."""
    stamps = np.unique(np.asarray(t, dtype=float))
    return stamps, (float(np.diff(stamps).max()) if len(stamps) > 1 else None)


def joint_state_completeness(bag: Path) -> dict:
    """Joint-state stamps, the whole milliseconds they span, and the largest gap (ms) of one bag."""
    from bags.reader import BagReader

    with BagReader(bag) as reader:
        t = reader.joint_states().t
    stamps_ms, gap_ms = stamp_gaps(np.round(t * 1e3))
    return {"bag": str(bag), "joint_state_stamps": int(len(stamps_ms)),
            "span_ms": int(stamps_ms[-1] - stamps_ms[0]) + 1 if len(stamps_ms) else 0,
            "largest_gap_ms": None if gap_ms is None else int(gap_ms)}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m bags.completeness", description=__doc__.split("\n\n")[0])
    p.add_argument("folder", type=Path, help="a bag, or a folder of runs each with a bag/")
    p.add_argument("--csv", type=Path, default=None, help="also write one row per bag here")
    args = p.parse_args(argv)
    bags = [args.folder] if (args.folder / "metadata.yaml").is_file() else sorted(args.folder.glob("*/bag"))
    if not bags:
        p.error(f"no bag in {args.folder}")
    rows = [joint_state_completeness(b) for b in bags]
    for row in rows:
        row["bag"] = str(Path(row["bag"]).relative_to(args.folder)) if len(bags) > 1 else row["bag"]
    lost = [r for r in rows if r["largest_gap_ms"] is None or r["largest_gap_ms"] > 1]
    for r in lost:
        print(f"{r['bag']}: {r['joint_state_stamps']} stamps over {r['span_ms']} ms, largest gap {r['largest_gap_ms']} ms")
    print(f"{len(rows)} bags, {len(lost)} with a /joint_states gap over 1 ms")
    if args.csv:
        with open(args.csv, "w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=list(rows[0]))
            writer.writeheader()
            writer.writerows(rows)
    return 1 if lost else 0


if __name__ == "__main__":
    raise SystemExit(main())
