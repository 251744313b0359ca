"""``python -m panda_bringup.study_compare``: bag_study tables of several robots side by side.

Each ``LABEL=DIR`` names a ``bag_study --out DIR`` (its ``<task>_study.json``) and what it ran on (e.g.
``gap``, ``gap_harsh``, ``gap_harsh+d1`` for ``--action-delay 1``). Per action space: SR sim (the shipped
policy's ROS-free evaluation, the same in every study), then per study the graph episodes' success rate
with its 95 % Wilson interval, the number of episodes and the mean ACC. Writes ``OUT.md`` and ``OUT.json``.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from panda_common.statistics import wilson_interval


def compare(task: str, studies: list[tuple[str, Path]]) -> tuple[str, list[dict]]:
    """The markdown table and its rows for ``studies`` (label, bag_study output directory)."""
    tables = []
    for label, out in studies:
        path = Path(out) / f"{task}_study.json"
        if not path.is_file():
            raise FileNotFoundError(f"{label}: {path} does not exist (run bag_study --out {out} first)")
        tables.append((label, {r["action_space"]: r for r in json.loads(path.read_text())}))
    spaces = list(dict.fromkeys(s for _, rows in tables for s in rows))
    header = "| space | SR sim [%] | " + " | ".join(f"SR {label} [%] (n) | ACC {label} [cm]" for label, _ in tables) + " |"
    lines = [f"### {task}: graph episodes per robot (SR [%] [95 % Wilson interval] (episodes) / ACC mean [cm])", "",
             header, "|---|---|" + "---|---|" * len(tables)]
    rows = []
    for space in spaces:
        sim = next((rows[space]["sr_sim"] for _, rows in tables if space in rows), None)
        cells, row = [], {"action_space": space, "sr_sim": sim, "studies": {}}
        for label, by_space in tables:
            r = by_space.get(space)
            if r is None or not r.get("episodes"):
                cells += ["–", "–"]
                continue
            n = int(r["episodes"])
            k = round(r["sr_gap"] * n / 100.0)
            lo, hi = wilson_interval(k, n)
            cells += [f"{r['sr_gap']:.0f} [{lo:.0f}, {hi:.0f}] ({n})", f"{r['acc_gap_cm']:.1f}"]
            row["studies"][label] = {"episodes": n, "successes": k, "sr": r["sr_gap"], "sr_ci95": [lo, hi],
                                     "acc_cm": r["acc_gap_cm"], "ecv_pct": r["ecv_pct"], "ote_rad": r["ote_rad"]}
        sim_text = "–" if sim is None else f"{sim:.0f}"
        lines.append(f"| {space} | {sim_text} | " + " | ".join(cells) + " |")
        rows.append(row)
    return "\n".join(lines) + "\n", rows


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m panda_bringup.study_compare", description=__doc__.split("\n\n")[0])
    p.add_argument("--task", choices=("reach", "push"), default="reach")
    p.add_argument("studies", nargs="+", metavar="LABEL=DIR", help="a bag_study output directory and its label")
    p.add_argument("--out", type=Path, required=True, help="output prefix (OUT.md, OUT.json)")
    args = p.parse_args(argv)
    studies = []
    for item in args.studies:
        label, sep, directory = item.partition("=")
        if not sep or not label or not directory:
            p.error(f"{item!r}: expected LABEL=DIR")
        studies.append((label, Path(directory)))
    try:
        text, rows = compare(args.task, studies)
    except FileNotFoundError as e:
        p.error(str(e))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.with_suffix(".md").write_text(text)
    args.out.with_suffix(".json").write_text(json.dumps(rows, indent=1) + "\n")
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
