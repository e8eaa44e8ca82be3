#!/usr/bin/env python3
"""The Markdown table of scripts/eval_adapt.sh's output folder (docs/INFERENCE.md):
one row per dataset, the EPE (Fl-all on KITTI) and seconds per pair after each adaptation
step count, then the classical baselines. Usage: scripts/adapt_table.py OUT"""
import json
import sys
from pathlib import Path

SETS = [("middlebury", "Middlebury"), ("sintel-clean", "Sintel clean"),
        ("sintel-final", "Sintel final"), ("kitti2012", "KITTI 2012"),
        ("kitti2015", "KITTI 2015"), ("chairs", "Flying Chairs")]
BASELINES = ["zero", "farneback", "dis-medium", "deepflow", "tvl1"]


def cell(o, kitti, seconds=True):
    s = f"{o['epe']:.2f}"
    if kitti and o.get("fl_all") is not None:
        s += f" ({o['fl_all']:.1f} %)"
    if seconds:
        s += f", {o['seconds']:.0f} s"
    return s


def main(out):
    rows, header = [], None
    for name, title in SETS:
        f = Path(out) / f"{name}.json"
        if not f.exists():
            continue
        evals = json.loads(f.read_text())
        kitti = name.startswith("kitti")
        adapt = [e for e in evals if " adapt " in e["method"]]
        counts = [int(e["method"].rsplit(" ", 1)[1]) for e in adapt]
        base = {e["method"]: e for e in evals if " adapt " not in e["method"]}
        if header is None:
            header = counts
            print("| set (pairs) | " + " | ".join(f"N = {k}" for k in counts) + " | "
                  + " | ".join(BASELINES) + " |")
            print("|---|" + "---:|" * (len(counts) + len(BASELINES)))
        pairs = len(adapt[0]["pairs"])
        cells = [cell(e["overall"], kitti) for e in adapt]
        cells += [cell(base[m]["overall"], kitti, False) if m in base else "" for m in BASELINES]
        rows.append(f"| {title} ({pairs}) | " + " | ".join(cells) + " |")
    print("\n".join(rows))


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "out/adapt-eval")
