#!/usr/bin/python3
"""Median wall time of one whole OccInpFlow training step in PyTorch on the CPU
(forward of both directions, masks, losses, backward, Adam step), after warm-up.

  /usr/bin/python3 bench/torch_step.py --preset lite --batch 4 --size 128x128 \
      [--switches bdw=1,exclude_occlusion=1,inpainting=1,refine=1] [--threads T] \
      [--steps K] [--warmup W] [--sampler spec|grid] [--json FILE]

median_cpu_ms is the process CPU time (all threads) of a step: on a shared, loaded machine
wall time inflates, CPU time much less.  Inputs are random images in [0, 1]: raw windows of (crop + 2*8) per side with p0 = (8, 8),
the network input being the crop itself (no jitter).  JSON:
{"framework": "pytorch", "preset", "batch", "h", "w", "median_step_ms", "steps_per_s",
 "threads", ...}
"""

import argparse
import json
import os
import statistics
import sys
import time

import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import occinpflow_torch as M  # noqa: E402

MARGIN = 8


def parse_size(s):
    h, _, w = s.lower().partition("x")
    return int(h), int(w or h)


def _loadavg():
    try:
        with open("/proc/loadavg") as f:
            return float(f.read().split()[0])
    except (OSError, ValueError, IndexError):
        return None


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--preset", default="lite", help="paper | lite | a config JSON")
    ap.add_argument("--batch", type=int, default=4)
    ap.add_argument("--size", default="128x128", help="HxW, multiples of 64")
    ap.add_argument("--switches", default="", help="e.g. bdw=1,exclude_occlusion=1,inpainting=1,refine=1 (default: all on)")
    ap.add_argument("--threads", type=int, default=os.cpu_count())
    ap.add_argument("--steps", type=int, default=5, help="timed steps")
    ap.add_argument("--warmup", type=int, default=2, help="untimed steps first (0 allowed)")
    ap.add_argument("--sampler", choices=["spec", "grid"], default="spec",
                    help="spec: our floor/gather sampler (SPEC's derivative convention); grid: grid_sample")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--lr", type=float, default=1e-4)
    ap.add_argument("--json", default="")
    a = ap.parse_args(argv)

    torch.set_num_threads(a.threads)
    torch.manual_seed(a.seed)
    h, w = parse_size(a.size)
    cfg = M.make_config(a.preset)
    preset = a.preset if a.preset in M.PRESETS else "custom"
    switches = M.make_switches(a.switches)
    params = M.init_params(cfg, a.seed)
    opt = M.make_optimizer(params, lr=a.lr)
    g = torch.Generator().manual_seed(a.seed + 1)
    N = a.batch
    raw1 = torch.rand(N, 3, h + 2 * MARGIN, w + 2 * MARGIN, generator=g)
    raw2 = torch.rand(N, 3, h + 2 * MARGIN, w + 2 * MARGIN, generator=g)
    p0 = torch.full((N, 2), float(MARGIN))
    img1 = raw1[:, :, MARGIN:MARGIN + h, MARGIN:MARGIN + w].contiguous()
    img2 = raw2[:, :, MARGIN:MARGIN + h, MARGIN:MARGIN + w].contiguous()

    def step():
        opt.zero_grad(set_to_none=True)
        r = M.step_forward(params, cfg, img1, img2, raw1, raw2, p0, switches,
                           sampler=a.sampler)
        r["loss"]["total"].backward()
        opt.step()
        return float(r["loss"]["total"])

    times = []
    cpu = []
    for k in range(a.warmup + a.steps):
        t0 = time.perf_counter()
        c0 = time.process_time()
        loss = step()
        dt = time.perf_counter() - t0
        dc = time.process_time() - c0
        if k >= a.warmup:
            times.append(dt)
            cpu.append(dc)
        print("step %d: %.1f ms (cpu %.1f ms)  loss %.5f%s" % (
            k, dt * 1e3, dc * 1e3, loss, "  (warm-up)" if k < a.warmup else ""), file=sys.stderr, flush=True)
    med = statistics.median(times)
    res = {"framework": "pytorch", "preset": preset, "batch": N, "h": h, "w": w,
           "median_step_ms": round(med * 1e3, 3), "steps_per_s": round(1.0 / med, 4),
           "threads": a.threads, "median_cpu_ms": round(statistics.median(cpu) * 1e3, 3),
           "loadavg_1min": _loadavg(), "switches": switches, "sampler": a.sampler,
           "steps": a.steps, "warmup": a.warmup, "min_step_ms": round(min(times) * 1e3, 3),
           "torch": torch.__version__}
    print("pytorch %s batch %d %dx%d threads %d: median %.1f ms/step, %.3f steps/s"
          % (preset, N, h, w, a.threads, med * 1e3, 1.0 / med))
    if a.json:
        with open(a.json, "w") as f:
            json.dump(res, f, indent=1)
            f.write("\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
