#!/usr/bin/python3
"""Does a change to the stage-1 losses help a trained model on real images? Fine-tunes a
checkpoint with the independent PyTorch implementation (bench/occinpflow_torch.py) on
`occflow layered` / `occflow synth` scenes and writes a checkpoint that `occflow eval
--model` reads, so both arms of an experiment are scored by occflow itself on the shared
real samples. A research probe (issue 30); nothing in the product depends on it.

  /usr/bin/python3 bench/torch_finetune_probe.py --init models/default.safetensors \\
      --train out/default-model/layered-train out/default-model/layered-large \\
      --steps 600 --lr 5e-5 --smooth-edge 10 --out /tmp/edge10.safetensors --threads 1

Training pairs: the training split (1) of each folder's FlyingChairs_train_val.txt, drawn
uniformly over all folders; CROPxCROP crops with raw windows of --margin (occflow's
loader), flips and frame swap (the default model's augmentation), SPEC's stage-1 switches
(refinement off, exclude_occlusion off, no L_a), Adam from a fresh state, lr cosine to
--lr-final x. --smooth-edge A weights L_s by exp(-A * mean_c |dI|) of the frame the flow
starts in (0: SPEC's unweighted L_s; the twin's lambdas["smooth_edge"]).
"""

import argparse
import math
import os
import sys
import time

import numpy as np
import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import occinpflow_torch as M  # noqa: E402


def read_img(path):
    """A binary PPM (P6, maxval 255: what `occflow layered` writes) as 3 x H x W in 0..1."""
    with open(path, "rb") as f:
        data = f.read()
    fields, pos = [], 0
    while len(fields) < 4:
        while data[pos:pos + 1].isspace():
            pos += 1
        if data[pos:pos + 1] == b"#":
            pos = data.index(b"\n", pos)
            continue
        end = pos
        while not data[end:end + 1].isspace():
            end += 1
        fields.append(data[pos:end])
        pos = end
    if fields[0] != b"P6" or fields[3] != b"255":
        raise ValueError("%s: not an 8-bit binary PPM" % path)
    w, h = int(fields[1]), int(fields[2])
    a = np.frombuffer(data[pos + 1:pos + 1 + 3 * w * h], np.uint8).reshape(h, w, 3)
    return torch.from_numpy(a.astype(np.float32) / 255.0).permute(2, 0, 1).contiguous()


def training_pairs(root):
    split = os.path.join(root, "FlyingChairs_train_val.txt")
    with open(split) as f:
        flags = [ln.strip() for ln in f if ln.strip()]
    base = os.path.join(root, "data")
    return [os.path.join(base, "%05d" % (i + 1)) for i, s in enumerate(flags) if s == "1"]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--init", required=True, help="checkpoint or weights-only model")
    ap.add_argument("--train", nargs="+", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--steps", type=int, default=600)
    ap.add_argument("--lr", type=float, default=5e-5)
    ap.add_argument("--lr-final", type=float, default=0.05)
    ap.add_argument("--batch", type=int, default=2)
    ap.add_argument("--crop", type=int, default=256)
    ap.add_argument("--margin", type=int, default=8)
    ap.add_argument("--smooth-edge", type=float, default=0.0)
    ap.add_argument("--lambdas", default="")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args()

    torch.set_num_threads(a.threads)
    torch.manual_seed(a.seed)
    params, cfg, meta = M.load_checkpoint(a.init)
    opt = M.make_optimizer(params, lr=a.lr)
    pairs = [p for r in a.train for p in training_pairs(r)]
    sw = M.make_switches("bdw=1,exclude_occlusion=0,inpainting=0,refine=0")
    lam = M.make_lambdas(a.lambdas or None)
    lam["smooth_edge"] = a.smooth_edge
    rng = np.random.default_rng(a.seed)
    C, t_train = a.crop, 0.0
    print("%d training pairs, smooth_edge %g" % (len(pairs), a.smooth_edge), flush=True)
    for s in range(1, a.steps + 1):
        t0 = time.time()
        lr = a.lr * (a.lr_final + (1 - a.lr_final) * 0.5 * (1 + math.cos(math.pi * (s - 1) / a.steps)))
        for g in opt.param_groups:
            g["lr"] = lr
        r1s, r2s, i1s, i2s, p0s = [], [], [], [], []
        for k in rng.integers(0, len(pairs), a.batch):
            r1, r2 = read_img(pairs[k] + "_img1.ppm"), read_img(pairs[k] + "_img2.ppm")
            if rng.random() < 0.5:
                r1, r2 = r1.flip(-1), r2.flip(-1)
            if rng.random() < 0.5:
                r1, r2 = r1.flip(-2), r2.flip(-2)
            if rng.random() < 0.5:
                r1, r2 = r2, r1
            H, W = r1.shape[-2:]
            rw, rh = max(C, min(C + 2 * a.margin, W)), max(C, min(C + 2 * a.margin, H))
            cx, cy = int(rng.integers(0, W - C + 1)), int(rng.integers(0, H - C + 1))
            wx, wy = min(max(cx - a.margin, 0), W - rw), min(max(cy - a.margin, 0), H - rh)
            i1s.append(r1[:, cy:cy + C, cx:cx + C])
            i2s.append(r2[:, cy:cy + C, cx:cx + C])
            r1s.append(r1[:, wy:wy + rh, wx:wx + rw])
            r2s.append(r2[:, wy:wy + rh, wx:wx + rw])
            p0s.append((cx - wx, cy - wy))
        opt.zero_grad()
        loss = M.step_forward(params, cfg, torch.stack(i1s), torch.stack(i2s), torch.stack(r1s),
                              torch.stack(r2s), torch.tensor(p0s, dtype=torch.float32), sw, lam,
                              sampler="grid")["loss"]
        loss["total"].backward()
        opt.step()
        t_train += time.time() - t0
        if s % 50 == 0 or s == a.steps:
            print("step %d: lr %.2g total %.4f photo %.4f smooth %.4f  %.2f s/step"
                  % (s, lr, loss["total"].item(), loss["photo"].item(), loss["smooth"].item(),
                     t_train / s), flush=True)
    M.save_checkpoint(a.out, params, cfg, preset=meta.get("preset", ""), step=a.steps)
    print("wrote %s" % a.out)


if __name__ == "__main__":
    main()
