#!/usr/bin/python3
"""How fast does OccInpFlow learn at all? Trains the independent PyTorch implementation
(bench/occinpflow_torch.py) on an `occflow synth` dataset and prints held-out EPE beside
the zero-flow EPE every few steps. A research probe for the demo's schedule (issue 7):
several times faster per step than occflow on lavapipe, so a budget question is answered
in minutes. Nothing in the product depends on it. Findings: bench/TWIN_FINDINGS.md.

  occflow synth --out /tmp/st --count 400 --size 144x144 --seed 1 --val-fraction 0
  occflow synth --out /tmp/sv --count 24 --size 128x128 --seed 1000003 --val-fraction 0
  /usr/bin/python3 bench/torch_train_probe.py --train /tmp/st --val /tmp/sv --steps 300 \\
      [--supervised] [--lr 4e-4] [--batch 2] [--crop 128] [--normalize moments|none] \\
      [--schedule const|cosine|linear|step] [--lr-final 0.1] [--warmup 0] \\
      [--stage2-steps 0 --stage2-lr 1e-4] [--lambdas '{"smooth": 0.05}'] \\
      [--augment] [--threads 1] [--json FILE]

Training samples are CROPxCROP crops at a random position of the frames, with raw windows
of the crop plus --margin (8, occflow's default) where the frame allows, as occflow's
loader cuts them (so 128x128 crops of 144x144 frames use the whole frame); stage-1 switches (refinement off, exclude_occlusion off, no L_a).
--stage2-steps N appends N steps of SPEC stage 2 (exclude_occlusion on) at --stage2-lr
after the stage-1 steps (the optimizer state carries over, as occflow's stages do).
--augment adds the demo's geometric augmentation (horizontal / vertical flips, frame
swap; both frames and raw frames alike); colour jitter is not modelled.
--supervised replaces the unsupervised loss by the mean EPE against the ground truth: an
upper bound on what the network can learn from a given number of steps.
Held-out evaluation runs the network on the full 128x128 validation frames (stage-1
switches). `train s` in the output is training time only (evaluations excluded).
"""

import argparse
import json
import math
import os
import sys
import time

import numpy as np
import torch
from PIL import Image

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import occinpflow_torch as M  # noqa: E402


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


def lr_at(a, s, total):
    """Learning-rate multiplier of step s (1-based) of `total` stage-1 steps."""
    if a.warmup and s <= a.warmup:
        return s / a.warmup
    if a.schedule == "const":
        return 1.0
    t = (s - a.warmup) / max(1, total - a.warmup)
    if a.schedule == "cosine":
        return a.lr_final + (1 - a.lr_final) * 0.5 * (1 + math.cos(math.pi * t))
    if a.schedule == "linear":
        return 1 - (1 - a.lr_final) * t
    if a.schedule == "step":          # x lr_final for the last third
        return 1.0 if t <= 2 / 3 else a.lr_final
    raise ValueError(a.schedule)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--train", required=True)
    ap.add_argument("--val", required=True)
    ap.add_argument("--steps", type=int, default=300, help="stage-1 steps")
    ap.add_argument("--eval-every", type=int, default=50)
    ap.add_argument("--lr", type=float, default=4e-4)
    ap.add_argument("--batch", type=int, default=2)
    ap.add_argument("--crop", type=int, default=128, help="square crop side (multiple of 64)")
    ap.add_argument("--margin", type=int, default=8, help="raw-window margin (SPEC section 4)")
    ap.add_argument("--normalize", choices=M.CORR_NORMALIZE, default="moments",
                    help="corr_normalize of the model (SPEC section 2.2 step 3)")
    ap.add_argument("--schedule", choices=["const", "cosine", "linear", "step"], default="const")
    ap.add_argument("--lr-final", type=float, default=0.1, help="final lr / lr of a decay")
    ap.add_argument("--warmup", type=int, default=0, help="linear lr warm-up steps")
    ap.add_argument("--stage2-steps", type=int, default=0)
    ap.add_argument("--stage2-lr", type=float, default=1e-4)
    ap.add_argument("--lambdas", default="", help='JSON, e.g. {"smooth": 0.05, "census": 0.01}')
    ap.add_argument("--augment", action="store_true", help="flips and frame swap")
    ap.add_argument("--supervised", action="store_true")
    ap.add_argument("--max-train", type=int, default=100000)
    ap.add_argument("--threads", type=int, default=os.cpu_count())
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", default="", help="append one JSON line with the curve and result")
    ap.add_argument("--head-scale", type=float, default=1.0,
                    help="multiply the flow-predicting convs (*.predict) at init (0: zero flow)")
    a = ap.parse_args()
    if a.crop % 64:
        raise SystemExit("--crop must be a multiple of 64")

    torch.set_num_threads(a.threads)
    torch.manual_seed(a.seed)
    cfg = M.make_config("lite")
    cfg["corr_normalize"] = a.normalize
    params = M.init_params(cfg, a.seed)
    if a.head_scale != 1.0:
        with torch.no_grad():
            for k, v in params.items():
                if ".predict." in k:
                    v.mul_(a.head_scale)
    opt = M.make_optimizer(params, lr=a.lr)
    train, val = load(a.train, a.max_train), load(a.val, 100000)
    sw1 = M.make_switches("bdw=1,exclude_occlusion=0,inpainting=0,refine=0")
    sw2 = M.make_switches("bdw=1,exclude_occlusion=1,inpainting=0,refine=0")
    lam = M.make_lambdas(a.lambdas or None)
    rng = np.random.default_rng(a.seed)
    CROP = a.crop

    def evaluate():
        e = z = 0.0
        with torch.no_grad():
            for i1, i2, f in val:
                V = M.forward(params, cfg, i1[None], i2[None], sw1, sampler=M.sample_grid)["flow"][:1]
                e += (V[0] - f).norm(dim=0).mean().item()
                z += f.norm(dim=0).mean().item()
        return e / len(val), z / len(val)

    curve = []
    t_train = 0.0
    e0, z0 = evaluate()
    curve.append((0, e0))
    print("step 0: held-out EPE %.3f (zero flow %.3f)" % (e0, z0), flush=True)
    total = a.steps + a.stage2_steps
    nonfinite = 0
    for s in range(1, total + 1):
        t0 = time.time()
        stage2 = s > a.steps
        lr = a.stage2_lr if stage2 else a.lr * lr_at(a, s, a.steps)
        for g in opt.param_groups:
            g["lr"] = lr
        idx = rng.integers(0, len(train), a.batch)
        r1 = torch.stack([train[i][0] for i in idx])
        r2 = torch.stack([train[i][1] for i in idx])
        gtr = torch.stack([train[i][2] for i in idx])
        if a.augment:
            for k in range(len(idx)):
                if rng.random() < 0.5:      # horizontal flip: u negated
                    r1[k], r2[k] = r1[k].flip(-1), r2[k].flip(-1)
                    gtr[k] = gtr[k].flip(-1) * torch.tensor([-1.0, 1.0]).view(2, 1, 1)
                if rng.random() < 0.5:      # vertical flip: v negated
                    r1[k], r2[k] = r1[k].flip(-2), r2[k].flip(-2)
                    gtr[k] = gtr[k].flip(-2) * torch.tensor([1.0, -1.0]).view(2, 1, 1)
                if not a.supervised and rng.random() < 0.5:   # frame swap (its gt would be
                    r1[k], r2[k] = r2[k].clone(), r1[k].clone()   # the backward flow)
        H, W = r1.shape[-2:]
        # as occflow's loader (data/augment.cpp): crop at a random (cx, cy); the raw window
        # keeps --margin around it where the frame allows, else it is shifted inward
        rw, rh = max(CROP, min(CROP + 2 * a.margin, W)), max(CROP, min(CROP + 2 * a.margin, H))
        c = [(int(rng.integers(0, W - CROP + 1)), int(rng.integers(0, H - CROP + 1))) for _ in idx]
        win = [(min(max(cx - a.margin, 0), W - rw), min(max(cy - a.margin, 0), H - rh)) for cx, cy in c]
        p0 = [(cx - wx, cy - wy) for (cx, cy), (wx, wy) in zip(c, win)]
        cut = lambda t, k: t[..., c[k][1]:c[k][1] + CROP, c[k][0]:c[k][0] + CROP]  # noqa: E731
        i1 = torch.stack([cut(r1[k], k) for k in range(len(idx))])
        i2 = torch.stack([cut(r2[k], k) for k in range(len(idx))])
        r1 = torch.stack([r1[k][:, wy:wy + rh, wx:wx + rw] for k, (wx, wy) in enumerate(win)])
        r2 = torch.stack([r2[k][:, wy:wy + rh, wx:wx + rw] for k, (wx, wy) in enumerate(win)])
        opt.zero_grad()
        r = M.step_forward(params, cfg, i1, i2, r1, r2, torch.tensor(p0, dtype=torch.float32),
                           sw2 if stage2 else sw1, lam, sampler="grid")
        loss = r["loss"]["total"]
        if a.supervised:
            gt = torch.stack([cut(gtr[k], k) for k in range(len(idx))])
            loss = (r["out"]["flow"][:len(idx)] - gt).norm(dim=1).mean()
        loss.backward()
        if all(torch.isfinite(p.grad).all() for p in params.values() if p.grad is not None):
            opt.step()
        else:
            nonfinite += 1
        t_train += time.time() - t0
        if s % a.eval_every == 0 or s == total:
            e, z = evaluate()
            curve.append((s, e))
            ph = float(r["loss"]["photo"])
            print("step %d: lr %.2g loss %.4f photo %.4f  held-out EPE %.3f (zero flow %.3f)  "
                  "train %.0f s" % (s, lr, loss.item(), ph, e, z, t_train), flush=True)
    best = min(curve[1:], key=lambda c: c[1]) if len(curve) > 1 else curve[0]
    print("final: EPE %.3f (%.0f%% of zero flow %.3f), best %.3f at step %d, %.0f s training, "
          "%.3f s/step%s" % (curve[-1][1], 100 * curve[-1][1] / z0, z0, best[1], best[0], t_train,
                             t_train / max(1, total),
                             ", %d non-finite steps skipped" % nonfinite if nonfinite else ""),
          flush=True)
    if a.json:
        rec = {k: v for k, v in vars(a).items() if k not in ("train", "val", "json")}
        rec.update({"zero_epe": z0, "final_epe": curve[-1][1], "best_epe": best[1],
                    "best_step": best[0], "curve": curve, "train_seconds": t_train,
                    "nonfinite": nonfinite})
        with open(a.json, "a") as f:
            f.write(json.dumps(rec) + "\n")


if __name__ == "__main__":
    main()
