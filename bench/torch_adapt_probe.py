#!/usr/bin/python3
"""Would a loss at the coarse levels' own resolution let adaptation leave a coarse-to-fine
trap? Adapts a model to one pair with the PyTorch twin (bench/occinpflow_torch.py): the
whole frame, batch 1, SPEC's stage-1 losses (BDW on, refinement off), plus
`--coarse-level W` times each coarse level's photometric and census terms on the frames
average-pooled to that level (the twin's lambdas["coarse_level"], not SPEC, not in
occflow). Writes a checkpoint that `occflow infer --model` / `eval --model` reads, so
occflow scores both arms. `--photo` / `--census` set lambda_p and lambda_c (SPEC 5 calls them
configurable: 1 and 0.01). A research probe (issue 30, docs/TRAINING.md); nothing in the
product depends on it.

  /usr/bin/python3 bench/torch_adapt_probe.py --init models/default.safetensors \\
      --img1 A.ppm --img2 B.ppm --steps 100 --coarse-level 0.25 --out /tmp/c.safetensors

Frames: binary PPM of a size that is a multiple of 64 (no padding here). Adam from a fresh
state at --lr (constant, occflow's adaptation default 2e-4).
"""

import argparse
import os
import sys
import time

import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import occinpflow_torch as M  # noqa: E402
from torch_finetune_probe import read_img  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--init", required=True, help="checkpoint or weights-only model")
    ap.add_argument("--img1", required=True)
    ap.add_argument("--img2", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--lr", type=float, default=2e-4)
    ap.add_argument("--coarse-level", type=float, default=0.0)
    ap.add_argument("--multiscale", type=float, default=0.0)
    ap.add_argument("--photo", type=float, default=1.0, help="lambda_p (SPEC: 1)")
    ap.add_argument("--census", type=float, default=0.01, help="lambda_c (SPEC: 0.01)")
    ap.add_argument("--threads", type=int, default=1)
    a = ap.parse_args()

    torch.set_num_threads(a.threads)
    params, cfg, meta = M.load_checkpoint(a.init)
    opt = M.make_optimizer(params, lr=a.lr)
    r1, r2 = read_img(a.img1).unsqueeze(0), read_img(a.img2).unsqueeze(0)
    H, W = r1.shape[-2:]
    if H % 64 or W % 64:
        sys.exit("%s: %dx%d is not a multiple of 64" % (a.img1, W, H))
    sw = M.make_switches("bdw=1,exclude_occlusion=0,inpainting=0,refine=0")
    lam = M.make_lambdas({"coarse_level": a.coarse_level, "multiscale": a.multiscale,
                          "photo": a.photo, "census": a.census})
    p0 = torch.zeros(1, 2)
    t0 = time.time()
    for s in range(1, a.steps + 1):
        opt.zero_grad()
        loss = M.step_forward(params, cfg, r1, r2, r1, r2, p0, sw, lam, sampler="grid")["loss"]
        loss["total"].backward()
        opt.step()
        if s % 10 == 0 or s == a.steps:
            print("step %d: total %.4f census %.4f coarse %.4f  %.2f s/step"
                  % (s, loss["total"].item(), loss["census"].item(), loss["coarse_level"].item(),
                     (time.time() - t0) / s), flush=True)
    M.save_checkpoint(a.out, params, cfg, preset=meta.get("preset", ""), step=a.steps)
    print("wrote %s" % a.out)


if __name__ == "__main__":
    main()
