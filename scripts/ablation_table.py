#!/usr/bin/env python3
"""The ablation's tables (issue 33) from the JSON that scripts/ablation_eval.sh writes.

Reads OUT/runs/seedS/bdwB-occO-inpI/eval-val.json (the held-out layered set) and, for the
all-off and all-on rows, eval-real-SET.json (the shared real samples), with the classical
baselines in OUT/eval-*-baselines.json. Prints Markdown: the eight rows (mean and sample
standard deviation over seeds of EPE all / noc / occ / out-of-frame / occluded-in-frame),
each idea's effect (the paired, per-seed difference with the idea on minus off, in each of
the four contexts of the other two switches), and the real samples beside the baselines.
Usage: scripts/ablation_table.py [OUT]   (default out/ablation)
"""
import json
import math
import os
import sys

out = sys.argv[1] if len(sys.argv) > 1 else "out/ablation"
runs = os.path.join(out, "runs")
KEYS = ["epe", "epe_noc", "epe_occ", "epe_oof", "epe_occ_in"]
NAMES = {"epe": "all", "epe_noc": "noc", "epe_occ": "occ", "epe_oof": "out of frame",
         "epe_occ_in": "occ in frame"}
REAL = ["middlebury", "sintel-clean", "sintel-final", "kitti2012", "kitti2015", "chairs"]
# The paper's Table 2 (OIFlow, TIP 2021) as issue 33 quotes it: all three ideas off, all on.
PAPER = {"chairs": (3.98, 2.62), "kitti2015": (10.32, 4.57), "sintel-final": (5.34, 4.13)}


def row_name(b, o, i):
    return f"bdw{b}-occ{o}-inp{i}"


def load(path):
    with open(path) as f:
        return json.load(f)


def mean_sd(xs):
    xs = [x for x in xs if x is not None]
    if not xs:
        return None, None
    m = sum(xs) / len(xs)
    sd = math.sqrt(sum((x - m) ** 2 for x in xs) / (len(xs) - 1)) if len(xs) > 1 else 0.0
    return m, sd


def cell(m, sd=None, d=3):
    if m is None:
        return "-"
    return f"{m:.{d}f}" if sd is None else f"{m:.{d}f} ± {sd:.{d}f}"


seeds = sorted(int(s[4:]) for s in os.listdir(runs) if s.startswith("seed"))
val = {}  # (row, seed) -> overall
for s in seeds:
    for m in range(8):
        b, o, i = m & 1, (m >> 1) & 1, (m >> 2) & 1
        p = os.path.join(runs, f"seed{s}", row_name(b, o, i), "eval-val.json")
        if os.path.exists(p):
            val[(m, s)] = load(p)["overall"]
done = sorted({s for (_, s) in val if all((m, s) in val for m in range(8))})
if not done:
    sys.exit(f"ablation_table: no seed under {runs} has all 8 rows evaluated "
             "(run scripts/ablation.sh, then scripts/ablation_eval.sh)")

print(f"### The eight rows on the held-out layered set (seeds {', '.join(map(str, done))})\n")
zero = val[(0, done[0])]["zero_epe"]
print("Mean ± sample standard deviation over the seeds; EPE in px; zero flow: "
      f"{zero:.3f} px over all pixels.\n")
print("| BDW | occlusion excluded | inpainting | " + " | ".join(f"EPE {NAMES[k]}" for k in KEYS)
      + " |")
print("|:-:|:-:|:-:|" + "---:|" * len(KEYS))
order = sorted(range(8), key=lambda m: ((m & 1) + ((m >> 1) & 1) + ((m >> 2) & 1), m))
for m in order:
    b, o, i = m & 1, (m >> 1) & 1, (m >> 2) & 1
    cells = [cell(*mean_sd([val[(m, s)][k] for s in done])) for k in KEYS]
    print(f"| {'x' if b else ''} | {'x' if o else ''} | {'x' if i else ''} | "
          + " | ".join(cells) + " |")

print("\n### Each idea's effect: EPE with it on minus off (negative: it helps)\n")
print("Paired by seed within each context of the other two switches: the mean ± sample "
      "standard deviation over the seeds of the per-seed differences; the last row of an idea "
      "averages each seed's four differences first. 'lower': in how many of the context x "
      "seed pairs it lowered the EPE of all pixels.\n")
print("| idea | context | " + " | ".join(f"Δ {NAMES[k]}" for k in KEYS) + " | lower (all) |")
print("|---|---|" + "---:|" * len(KEYS) + ":-:|")
for bit, idea in [(0, "BDW"), (1, "occlusion exclusion"), (2, "inpainting")]:
    others = [x for x in range(3) if x != bit]
    tot = {k: [[] for _ in done] for k in KEYS}  # per seed, the four contexts' differences
    for ctx in range(4):
        base = sum(((ctx >> j) & 1) << others[j] for j in range(2))
        on = base | (1 << bit)
        label = ", ".join(f"{['bdw', 'occ', 'inp'][others[j]]} {(ctx >> j) & 1}"
                          for j in range(2))
        diffs = {}
        for k in KEYS:
            d = [None if val[(on, s)][k] is None or val[(base, s)][k] is None
                 else val[(on, s)][k] - val[(base, s)][k] for s in done]
            diffs[k] = d
            for j, x in enumerate(d):
                tot[k][j].append(x)
        lower = sum(1 for x in diffs["epe"] if x is not None and x < 0)
        print(f"| {idea} | {label} | "
              + " | ".join(cell(*mean_sd(diffs[k])) for k in KEYS)
              + f" | {lower}/{len(done)} |")
    # Over the contexts: each seed's mean difference, then their mean and spread.
    avg = {k: [None if None in per else sum(per) / len(per) for per in tot[k]] for k in KEYS}
    lower = sum(1 for per in tot["epe"] for x in per if x is not None and x < 0)
    print(f"| **{idea}** | **mean of the four** | "
          + " | ".join(cell(*mean_sd(avg[k])) for k in KEYS) + f" | {lower}/{4 * len(done)} |")

print("\n### All off and all on against the paper's endpoints\n")
a = mean_sd([val[(0, s)]["epe"] for s in done])
z = mean_sd([val[(7, s)]["epe"] for s in done])
print("| set | all off | all on | all on / all off |\n|---|---:|---:|---:|")
print(f"| ours: layered, held out | {cell(*a)} | {cell(*z)} | {z[0] / a[0]:.2f} |")
for k, (p0, p1) in PAPER.items():
    print(f"| paper: {k} | {p0:.2f} | {p1:.2f} | {p1 / p0:.2f} |")

# The shared real samples: the all-off and all-on rows beside the classical baselines.
real_rows = [(0, "all off"), (7, "all on")]
have = [st for st in REAL
        if all(os.path.exists(os.path.join(runs, f"seed{s}", row_name(m & 1, (m >> 1) & 1,
                                                                      (m >> 2) & 1),
                                            f"eval-real-{st}.json"))
               for s in done for m, _ in real_rows)]
if have:
    print("\n### The shared real samples (EPE all; Fl-all % on KITTI)\n")
    print("Mean ± sample standard deviation over the seeds for the two rows; the baselines "
          "once.\n")
    methods = []
    base = {}
    for st in have:
        p = os.path.join(out, f"eval-real-baselines-{st}.json")
        if os.path.exists(p):
            for e in load(p):
                base[(e["method"], st)] = e["overall"]
                if e["method"] not in methods:
                    methods.append(e["method"])
    print("| set | " + " | ".join(n for _, n in real_rows) + " | " + " | ".join(methods) + " |")
    print("|---|" + "---:|" * (len(real_rows) + len(methods)))

    def fmt_cell(epe, fl):
        return cell(*epe, 2) + ("" if fl[0] is None else f" ({cell(*fl, 1)} %)")

    for st in have:
        cells = []
        for m, _ in real_rows:
            ev = [load(os.path.join(runs, f"seed{s}", row_name(m & 1, (m >> 1) & 1, (m >> 2) & 1),
                                    f"eval-real-{st}.json"))["overall"] for s in done]
            cells.append(fmt_cell(mean_sd([e["epe"] for e in ev]),
                                  mean_sd([e["fl_all"] for e in ev])))
        for meth in methods:
            e = base.get((meth, st))
            cells.append("-" if e is None else
                         fmt_cell((e["epe"], None), (e["fl_all"], None)))
        print(f"| {st} | " + " | ".join(cells) + " |")
