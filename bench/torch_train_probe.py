#!/usr/bin/python3
"""How fast does OccInpFlow learn at all? Trains the independent PyTorch implementation
(bench/occinpflow_torch.py) on an `occflow synth` dataset and prints held-out EPE beside
the zero-flow EPE every few steps. A research probe for the demo's schedule (issue 7):
about 5x faster per step than occflow on lavapipe, so a budget question is answered in
minutes. Nothing in the product depends on it.

  occflow synth --out /tmp/st --count 400 --size 144x144 --seed 1 --val-fraction 0
  occflow synth --out /tmp/sv --count 24 --size 128x128 --seed 1000003 --val-fraction 0
  /usr/bin/python3 bench/torch_train_probe.py --train /tmp/st --val /tmp/sv --steps 300 \
      [--supervised] [--lr 4e-4] [--batch 2] [--lambdas '{"smooth": 0.05}']

Training samples are 128x128 crops at a random offset p0 of the full frames (the raw
frames of BDW), no jitter; stage-1 switches (refinement off). --supervised replaces the
unsupervised loss by the mean EPE against the ground truth: an upper bound on what the
network can learn from a given number of steps.
"""

import argparse
import os
import sys
import time

import numpy as np
import torch
from PIL import Image

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import occinpflow_torch as M  # noqa: E402

CROP = 128


def read_flo(path):
    with open(path, "rb") as f:
        if np.frombuffer(f.read(4), np.float32)[0] != 202021.25:
            raise ValueError("%s: not a .flo file" % path)
        w, h = np.frombuffer(f.read(8), np.int32)
        d = np.frombuffer(f.read(), np.float32).reshape(h, w, 2)
    return torch.from_numpy(d.copy()).permute(2, 0, 1)


def read_img(path):
    a = np.asarray(Image.open(path).convert("RGB"), np.float32) / 255.0
    return torch.from_numpy(a.copy()).permute(2, 0, 1)


def load(root, limit):
    names = sorted(f[:5] for f in os.listdir(os.path.join(root, "data")) if f.endswith("_img1.ppm"))
    out = []
    for n in names[:limit]:
        b = os.path.join(root, "data", n)
        out.append((read_img(b + "_img1.ppm"), read_img(b + "_img2.ppm"), read_flo(b + "_flow.flo")))
    if not out:
        raise SystemExit("%s: no samples (expected the occflow synth / Flying Chairs layout)" % root)
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--train", required=True)
    ap.add_argument("--val", required=True)
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--eval-every", type=int, default=50)
    ap.add_argument("--lr", type=float, default=4e-4)
    ap.add_argument("--batch", type=int, default=2)
    ap.add_argument("--lambdas", default="", help='JSON, e.g. {"smooth": 0.05, "census": 0.01}')
    ap.add_argument("--supervised", action="store_true")
    ap.add_argument("--max-train", type=int, default=100000)
    ap.add_argument("--threads", type=int, default=os.cpu_count())
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args()

    torch.set_num_threads(a.threads)
    torch.manual_seed(a.seed)
    cfg = M.make_config("lite")
    params = M.init_params(cfg, a.seed)
    opt = M.make_optimizer(params, lr=a.lr)
    train, val = load(a.train, a.max_train), load(a.val, 100000)
    sw = M.make_switches("bdw=1,exclude_occlusion=0,inpainting=0,refine=0")
    lam = M.make_lambdas(a.lambdas or None)
    rng = np.random.default_rng(a.seed)

    def evaluate():
        e = z = 0.0
        with torch.no_grad():
            for i1, i2, f in val:
                V = M.forward(params, cfg, i1[None], i2[None], sw, sampler=M.sample_grid)["flow"][:1]
                e += (V[0] - f).norm(dim=0).mean().item()
                z += f.norm(dim=0).mean().item()
        return e / len(val), z / len(val)

    t0 = time.time()
    print("step 0: held-out EPE %.3f (zero flow %.3f)" % evaluate(), flush=True)
    for s in range(1, a.steps + 1):
        idx = rng.integers(0, len(train), a.batch)
        r1 = torch.stack([train[i][0] for i in idx])
        r2 = torch.stack([train[i][1] for i in idx])
        H, W = r1.shape[-2:]
        p0 = [(int(rng.integers(0, W - CROP + 1)), int(rng.integers(0, H - CROP + 1))) for _ in idx]
        cut = lambda t, k: t[..., p0[k][1]:p0[k][1] + CROP, p0[k][0]:p0[k][0] + CROP]  # noqa: E731
        i1 = torch.stack([cut(r1[k], k) for k in range(len(idx))])
        i2 = torch.stack([cut(r2[k], k) for k in range(len(idx))])
        opt.zero_grad()
        r = M.step_forward(params, cfg, i1, i2, r1, r2, torch.tensor(p0, dtype=torch.float32), sw,
                           lam, sampler="grid")
        loss = r["loss"]["total"]
        if a.supervised:
            gt = torch.stack([cut(train[i][2], k) for k, i in enumerate(idx)])
            loss = (r["out"]["flow"][:len(idx)] - gt).norm(dim=1).mean()
        loss.backward()
        opt.step()
        if s % a.eval_every == 0 or s == a.steps:
            e, z = evaluate()
            print("step %d: loss %.4f  held-out EPE %.3f (zero flow %.3f)  %.0f s"
                  % (s, loss.item(), e, z, time.time() - t0), flush=True)


if __name__ == "__main__":
    main()
