#!/usr/bin/python3
"""Write a training-step dump (SPEC section 8) and its checkpoint from the PyTorch side.

  /usr/bin/python3 bench/make_dump.py --preset lite --batch 2 --size 64x64 \
      --dump step.safetensors --checkpoint ckpt.safetensors \
      [--switches refine=1,...] [--lambdas '{"census": 0.01}'] [--alpha1 0.05 --alpha2 0.5] \
      [--seed 0] [--dtype float32|float64] [--from-checkpoint CKPT] [--jitter 0.05] [--margin 8]

Inputs: random raw frames of (crop + 2*margin) per side; per-sample crop offsets p0 that
differ between samples (margin -1 .. +1); the network input img = crop*(1-jitter) +
jitter/2, so a checker notices when the losses use the network input instead of the
un-jittered crops.  The dump holds in.*, out.* (with the per-level refinement masks
out.occ_{f,b}.{0..4,final}), loss.* and grad.* of every parameter, all F32.
"""

import argparse
import os
import sys

import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import occinpflow_torch as M  # noqa: E402
from torch_step import parse_size  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--preset", default="lite", help="paper | lite | a config JSON")
    ap.add_argument("--batch", type=int, default=2)
    ap.add_argument("--size", default="64x64")
    ap.add_argument("--switches", default="")
    ap.add_argument("--lambdas", default="")
    ap.add_argument("--alpha1", type=float, default=M.ALPHA1)
    ap.add_argument("--alpha2", type=float, default=M.ALPHA2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--dtype", choices=["float32", "float64"], default="float32",
                    help="precision of the computation (the file is F32 either way)")
    ap.add_argument("--from-checkpoint", default="", help="use these weights instead of a seeded init")
    ap.add_argument("--jitter", type=float, default=0.05)
    ap.add_argument("--margin", type=int, default=8)
    ap.add_argument("--threads", type=int, default=os.cpu_count())
    ap.add_argument("--dump", required=True)
    ap.add_argument("--checkpoint", required=True)
    a = ap.parse_args(argv)

    torch.set_num_threads(a.threads)
    dt = torch.float64 if a.dtype == "float64" else torch.float32
    h, w = parse_size(a.size)
    if a.from_checkpoint:
        params, cfg, meta = M.load_checkpoint(a.from_checkpoint, dtype=dt)
        preset = meta.get("preset", "")
    else:
        cfg = M.make_config(a.preset)
        preset = a.preset if a.preset in M.PRESETS else "custom"
        params = M.init_params(cfg, a.seed, dtype=dt)
    switches = M.make_switches(a.switches)
    lambdas = M.make_lambdas(a.lambdas)

    N, mg = a.batch, a.margin
    g = torch.Generator().manual_seed(a.seed + 1000)
    raw1 = torch.rand(N, 3, h + 2 * mg, w + 2 * mg, generator=g)
    raw2 = torch.rand(N, 3, h + 2 * mg, w + 2 * mg, generator=g)
    off = [(n % 3) - 1 for n in range(N)], [((n + 1) % 3) - 1 for n in range(N)]
    if mg == 0:
        off = [0] * N, [0] * N
    p0 = torch.tensor([[mg + off[0][n], mg + off[1][n]] for n in range(N)], dtype=torch.float32)
    c1 = M.crop_raw(raw1, p0, h, w)
    c2 = M.crop_raw(raw2, p0, h, w)
    img1 = c1 * (1 - a.jitter) + 0.5 * a.jitter
    img2 = c2 * (1 - a.jitter) + 0.5 * a.jitter
    ins = {"in.img1": img1, "in.img2": img2, "in.raw1": raw1, "in.raw2": raw2, "in.p0": p0}

    res, book = M.run_step(params, cfg, *(t.to(dt) for t in (img1, img2, raw1, raw2, p0)),
                           switches=switches, lambdas=lambdas, alpha1=a.alpha1, alpha2=a.alpha2)
    tensors = dict(ins)
    tensors.update(res)
    tensors = {k: v.detach().to(torch.float32).contiguous() for k, v in tensors.items()}
    meta = M.dump_metadata(cfg, preset, switches, lambdas, a.alpha1, a.alpha2,
                           "bench/make_dump.py (PyTorch %s, %s)" % (torch.__version__, a.dtype))
    M.write_safetensors(a.dump, tensors, meta)
    M.save_checkpoint(a.checkpoint, params, cfg, preset=preset)
    print("wrote %s (%d tensors) and %s; losses: %s" % (
        a.dump, len(tensors), a.checkpoint,
        ", ".join("%s %.6g" % (t, float(res["loss." + t])) for t in M.LOSS_TERMS)))
    closest = min(book.log.items(), key=lambda kv: kv[1]["min_abs_margin"])
    print("closest occlusion tie: mask %s, |margin| %.3g px" % (closest[0], closest[1]["min_abs_margin"]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
