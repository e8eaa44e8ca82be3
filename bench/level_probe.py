#!/usr/bin/python3
"""Where does the coarse-to-fine search lose an object? Runs a model (the PyTorch twin,
bench/occinpflow_torch.py, forward only) on one KITTI pair and prints, for each decoded
level, the mean predicted flow (in full-resolution pixels) over the ground truth's pixels
of a motion range beside the truth's mean there; then, per level, where the cost volume
peaks over those pixels against the displacement the truth needs beyond the level's prior
flow (does a match exist in the features at all?). A research probe (issue 30, docs/
TRAINING.md); nothing in the product depends on it.

  convert image_2/000010_10.png /tmp/a.ppm; convert image_2/000010_11.png /tmp/b.ppm
  /usr/bin/python3 bench/level_probe.py --model models/default.safetensors \\
      --img1 /tmp/a.ppm --img2 /tmp/b.ppm --kitti-gt flow_occ/000010_10.png [--range 20:80]
  (or --flo-gt F.flo for a .flo ground truth; --box X0:Y0:X1:Y1 keeps a region's pixels)

The KITTI ground truth PNG is read through ImageMagick's `convert` (16-bit RGB; u, v =
(R, G - 32768) / 64, valid = B > 0). The frames are replicate-padded to multiples of 64
like occflow's inference; refinement is off (a stage-1 model).
"""

import argparse
import os
import subprocess
import sys

import numpy as np
import torch
import torch.nn.functional as F

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import occinpflow_torch as M  # noqa: E402
from torch_finetune_probe import read_img  # noqa: E402


def read_kitti_gt(path):
    raw = subprocess.run(["convert", path, "-depth", "16", "rgb:-"], check=True,
                         capture_output=True).stdout
    w, h = (int(v) for v in subprocess.run(["identify", "-format", "%w %h", path], check=True,
                                           capture_output=True, text=True).stdout.split())
    g = np.frombuffer(raw, "<u2").reshape(h, w, 3).astype(np.float64)
    return (g[..., :2] - 32768) / 64, g[..., 2] > 0


def read_flo(path):
    """A Middlebury .flo (the ground truth of Flying Chairs, Sintel, Middlebury) as (flow,
    valid); unknown flow (|u| or |v| >= 1e9) is invalid."""
    with open(path, "rb") as f:
        if np.frombuffer(f.read(4), "<f4")[0] != 202021.25:
            raise SystemExit("%s: not a .flo file" % path)
        w, h = (int(v) for v in np.frombuffer(f.read(8), "<i4"))
        flow = np.frombuffer(f.read(), "<f4").reshape(h, w, 2).astype(np.float64)
    return flow, (np.abs(flow) < 1e9).all(axis=2)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--model", required=True)
    ap.add_argument("--img1", required=True)
    ap.add_argument("--img2", required=True)
    gt_arg = ap.add_mutually_exclusive_group(required=True)
    gt_arg.add_argument("--kitti-gt", help="a KITTI flow PNG")
    gt_arg.add_argument("--flo-gt", help="a .flo ground truth")
    ap.add_argument("--range", default="20:80", help="ground-truth magnitudes LO:HI (px)")
    ap.add_argument("--box", help="only pixels in X0:Y0:X1:Y1 (full-resolution, X1 Y1 excluded)")
    ap.add_argument("--threads", type=int, default=2)
    a = ap.parse_args()
    torch.set_num_threads(a.threads)
    params, cfg, _ = M.load_checkpoint(a.model, requires_grad=False)
    i1, i2 = read_img(a.img1), read_img(a.img2)
    _, h, w = i1.shape
    H, W = (h + 63) // 64 * 64, (w + 63) // 64 * 64
    pad = lambda t: F.pad(t[None], (0, W - w, 0, H - h), mode="replicate")  # noqa: E731
    gt, valid = read_kitti_gt(a.kitti_gt) if a.kitti_gt else read_flo(a.flo_gt)
    lo, hi = (float(v) for v in a.range.split(":"))
    mag = np.linalg.norm(gt, axis=2)
    sel = valid & (mag >= lo) & (mag < hi)
    if a.box:
        x0, y0, x1, y1 = (int(v) for v in a.box.split(":"))
        inside = np.zeros_like(sel)
        inside[y0:y1, x0:x1] = True
        sel &= inside
    ys, xs = np.nonzero(sel)
    print("%d ground-truth pixels at %g-%g px; their mean flow (%.2f, %.2f)"
          % (len(ys), lo, hi, gt[sel, 0].mean(), gt[sel, 1].mean()))
    trace, corr_trace = [], []
    sw = M.make_switches("refine=0")
    with torch.no_grad():
        out = M.forward(params, cfg, pad(i1), pad(i2), sw, sampler=M.sample_grid, trace=trace,
                        corr_trace=corr_trace)
    levels = [(i, l, V) for i, l, V in trace] + [("full", 0, out["flow"])]
    for i, l, V in levels:
        f = V[0].numpy().astype(np.float64) * (2 ** l)
        s = 2 ** l
        # the level's pixel whose centre is nearest each full-resolution pixel's
        yy = np.clip(((ys + 0.5) / s).astype(int), 0, f.shape[1] - 1)
        xx = np.clip(((xs + 0.5) / s).astype(int), 0, f.shape[2] - 1)
        u, v = f[0, yy, xx], f[1, yy, xx]
        err = np.hypot(u - gt[sel, 0], v - gt[sel, 1])
        print("level %s (1/%d, %dx%d): predicted mean (%.2f, %.2f) full-res px, EPE %.2f"
              % (i, s, f.shape[2], f.shape[1], u.mean(), v.mean(), err.mean()))
    # The cost volume at the selected pixels: where it peaks, against the displacement the
    # truth needs beyond the level's prior flow (both in level pixels).
    r = cfg["search_radius"]
    d = 2 * r + 1
    print("cost volume over those pixels (level pixels; 'needed' = truth / 2^l - prior):")
    for i, l, Vh, corr in corr_trace:
        s = 2 ** l
        c = corr[0].numpy().astype(np.float64)  # (d*d, h, w): the forward direction
        hh, ww = c.shape[1:]
        yy = np.clip(((ys + 0.5) / s).astype(int), 0, hh - 1)
        xx = np.clip(((xs + 0.5) / s).astype(int), 0, ww - 1)
        cell = np.unique(yy * ww + xx)  # each level pixel once
        cy, cx = cell // ww, cell % ww
        prior = Vh[0].numpy().astype(np.float64)[:, cy, cx]
        # the truth at a level pixel: the mean over the selected full-resolution pixels in it
        key = yy * ww + xx
        need = np.stack([np.array([gt[sel, k][key == c0].mean() for c0 in cell]) for k in (0, 1)])
        need = need / s - prior
        vol = c[:, cy, cx]  # (d*d, cells)
        j = vol.argmax(0)
        pdx, pdy = j % d - r, j // d - r
        ndx, ndy = np.rint(need[0]).astype(int), np.rint(need[1]).astype(int)
        inside = (np.abs(ndx) <= r) & (np.abs(ndy) <= r)
        jt = np.where(inside, (ndy + r) * d + (ndx + r), 0)
        at_true = vol[jt, np.arange(len(cell))]
        at_zero = vol[r * d + r]
        hit = inside & (pdx == ndx) & (pdy == ndy)
        print("  level %d (1/%d): %d cells, needed (%.2f, %.2f) mean, %.0f %% inside the radius;"
              " peak at the needed offset in %.0f %%, at zero in %.0f %%; peak (%.2f, %.2f) mean;"
              " cost at needed %.3f, at zero %.3f, peak %.3f"
              % (i, s, len(cell), need[0].mean(), need[1].mean(), 100 * inside.mean(),
                 100 * hit.mean(), 100 * ((pdx == 0) & (pdy == 0)).mean(), pdx.mean(), pdy.mean(),
                 at_true[inside].mean() if inside.any() else float("nan"), at_zero.mean(),
                 vol.max(0).mean()))


if __name__ == "__main__":
    main()
