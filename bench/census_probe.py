#!/usr/bin/env python3
"""SPEC 5's census distance (7x7, soft Hamming, then psi) and photometric error (mean_c
psi(I1 - I2~), RGB in 0..1) of frame 1 against frame 2 warped by each given flow, averaged
over a region: does each term of the unsupervised loss prefer the ground truth to a model's
flow there? A diagnostic for docs/TRAINING.md, not a test.

  bench/census_probe.py IMG1.ppm IMG2.ppm [--region Y0:Y1,X0:X1] [--pool K] NAME=FLOW.flo ...

--pool K averages the frames and the flows over K x K blocks (flows divided by K) first,
as a pyramid level 1/K sees them; the region stays in full-resolution pixels.

Frames are binary PPM (P6); flows are Middlebury .flo. Warping is bilinear with the sample
position clamped to the frame (the loss's own invalid-pixel weighting is not modelled), and
pixels within 3 of the border are left out of both terms (the loss leaves them out of the
census term only). Needs numpy only.
"""
import argparse
import sys

import numpy as np


def read_ppm(path):
    with open(path, "rb") as f:
        data = f.read()
    parts = data.split(maxsplit=4)
    if parts[0] != b"P6" or int(parts[3]) != 255:
        sys.exit(f"{path}: not an 8-bit binary PPM (P6)")
    w, h = int(parts[1]), int(parts[2])
    return np.frombuffer(parts[4], np.uint8)[: w * h * 3].reshape(h, w, 3).astype(np.float64)


def read_flo(path):
    with open(path, "rb") as f:
        data = f.read()
    if np.frombuffer(data[:4], np.float32)[0] != 202021.25:
        sys.exit(f"{path}: not a .flo file")
    w, h = np.frombuffer(data[4:12], np.int32)
    return np.frombuffer(data[12:], np.float32).reshape(h, w, 2).astype(np.float64)


def grey(rgb):  # SPEC 5: 0..255
    return 0.2989 * rgb[..., 0] + 0.5870 * rgb[..., 1] + 0.1140 * rgb[..., 2]


def pool(a, k):
    h, w = a.shape
    return a.reshape(h // k, k, w // k, k).mean((1, 3))


def warp(img, flow):
    h, w = img.shape
    ys, xs = np.mgrid[0:h, 0:w].astype(np.float64)
    x = np.clip(xs + flow[..., 0], 0, w - 1.000001)
    y = np.clip(ys + flow[..., 1], 0, h - 1.000001)
    x0, y0 = np.floor(x).astype(int), np.floor(y).astype(int)
    fx, fy = x - x0, y - y0
    return (img[y0, x0] * (1 - fx) * (1 - fy) + img[y0, x0 + 1] * fx * (1 - fy) +
            img[y0 + 1, x0] * (1 - fx) * fy + img[y0 + 1, x0 + 1] * fx * fy)


def census_transform(g):
    h, w = g.shape
    padded = np.zeros((h + 6, w + 6))
    padded[3:-3, 3:-3] = g
    out = []
    for dy in range(-3, 4):
        for dx in range(-3, 4):
            d = padded[3 + dy:3 + dy + h, 3 + dx:3 + dx + w] - g
            out.append(d / np.sqrt(0.81 + d * d))
    return np.stack(out)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("img1")
    ap.add_argument("img2")
    ap.add_argument("flows", nargs="+", help="NAME=FLOW.flo")
    ap.add_argument("--region", help="Y0:Y1,X0:X1 (default: the whole frame)")
    ap.add_argument("--pool", type=int, default=1, help="average over K x K blocks first")
    a = ap.parse_args()
    rgb1, rgb2 = read_ppm(a.img1), read_ppm(a.img2)
    g1, g2 = grey(rgb1), grey(rgb2)
    if g1.shape != g2.shape:
        sys.exit(f"{a.img1} and {a.img2} differ in size")
    K = a.pool
    if K < 1 or g1.shape[0] % K or g1.shape[1] % K:
        sys.exit(f"--pool {K} does not divide {g1.shape[1]}x{g1.shape[0]}")
    g1, g2 = pool(g1, K), pool(g2, K)
    c1, c2 = [np.stack([pool(rgb[..., c], K) / 255 for c in range(3)]) for rgb in (rgb1, rgb2)]
    h, w = g1.shape
    keep = np.zeros((h, w), bool)
    keep[3:-3, 3:-3] = True
    if a.region:
        (y0, y1), (x0, x1) = [map(int, s.split(":")) for s in a.region.split(",")]
        box = np.zeros_like(keep)
        box[y0 // K:-(-y1 // K), x0 // K:-(-x1 // K)] = True
        keep &= box
    t1 = census_transform(g1)
    for item in a.flows:
        name, _, path = item.partition("=")
        flow = read_flo(path) if path != "zero" else np.zeros((h * K, w * K, 2))
        if flow.shape[:2] != (h * K, w * K):
            sys.exit(f"{path}: {flow.shape[1]}x{flow.shape[0]}, the frames are {w * K}x{h * K}")
        flow = np.stack([pool(flow[..., c], K) for c in (0, 1)], -1) / K
        d = (t1 - census_transform(warp(g2, flow))) ** 2
        dist = (d / (0.1 + d)).sum(0)
        photo = np.mean([(np.abs(c1[c] - warp(c2[c], flow)) + 0.01) ** 0.4 for c in range(3)], 0)
        print(f"{name:12s} census loss {np.mean((dist[keep] + 0.01) ** 0.4):.3f}"
              f"  (distance {dist[keep].mean():.2f})  photometric {photo[keep].mean():.4f}"
              f" over {keep.sum()} pixels")


if __name__ == "__main__":
    main()
