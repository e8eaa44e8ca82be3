#!/usr/bin/python3
"""Independent check of a training-step dump (SPEC section 8) against PyTorch.

  /usr/bin/python3 bench/check_dump.py DUMP.safetensors CHECKPOINT.safetensors
      [--tol-out 1e-4] [--tol-loss 1e-4] [--tol-grad 1e-3] [--no-dump-masks]
      [--no-float32] [--threads T] [--all]

Loads the checkpoint's weights and the dump's inputs, recomputes the step (forward, masks,
losses, backward) in float64 and in float32, and prints for every output, loss term and
gradient the relative error  max|a - b| / (max|b| + 1e-6)  of the dump (a) against float64
(b), and, as the float32 noise floor, of PyTorch float32 against float64.  Exit status 1 if
any dump error exceeds its tolerance, a tensor is missing, or an occlusion mask of the dump
differs from ours other than on a near-tie; 0 otherwise; 2 on unreadable input.

Tolerances: outputs 1e-4, losses 1e-4, gradients 1e-3, each raised to 10x PyTorch's own
float32 error of that tensor where that is larger.  Why: the step's gradients are badly
conditioned (a relative weight perturbation of 1e-10 moves the `paper` predict-layer bias
gradients by 5e-7, linearly: cancellation in sums over pixels, levels and both directions,
not kinks), so any float32 implementation carries ~1e-3 there; a fixed 1e-3 would fail a
correct float32 step while a real bug (a wrong term, sign, border or convention) moves
some tensor by far more than 10x float32 rounding.

Occlusion masks are thresholds; on a near-tie float32 and float64 may decide differently
and the difference then spreads (an inpainted pixel or not).  By default the dump's masks
replace ours wherever the dump has them: out.occ_f / out.occ_b (the losses' masks, from the
output flows) and, if present, the refinement masks out.occ_{f,b}.{0..4} of decoded level i
and out.occ_{f,b}.final of the full-resolution refinement.  Every substitution is reported
(how many pixels flipped and the largest |margin| among them, in pixels of that level); a
flip with |margin| above --tie-tol x max(1, max|flow|) is a real disagreement and fails.
"""

import argparse
import json
import os
import sys

import numpy as np
import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import occinpflow_torch as M  # noqa: E402

INPUTS = ("in.img1", "in.img2", "in.raw1", "in.raw2", "in.p0")


def rel_err(a, b):
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    if a.shape != b.shape:
        return float("inf")
    if a.size == 0:
        return 0.0
    return float(np.abs(a - b).max() / (np.abs(b).max() + 1e-6))


def meta_json(meta, key, default, warn):
    if key not in meta:
        warn.append("metadata lacks %r; using %s" % (key, json.dumps(default)))
        return default
    return json.loads(meta[key])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("dump")
    ap.add_argument("checkpoint")
    ap.add_argument("--tol-out", type=float, default=1e-4, help="out.flow_*")
    ap.add_argument("--tol-loss", type=float, default=1e-4, help="loss.*")
    ap.add_argument("--tol-grad", type=float, default=1e-3, help="grad.*")
    ap.add_argument("--floor-factor", type=float, default=10.0,
                    help="a tensor's tolerance is max(its base tolerance, floor-factor x PyTorch's own "
                         "float32-vs-float64 error of it); 0 turns this off")
    ap.add_argument("--tie-tol", type=float, default=1e-3,
                    help="a mask flip counts as a near-tie when |margin| <= tie-tol * max(1, max|flow|)")
    ap.add_argument("--no-dump-masks", action="store_true", help="never substitute the dump's masks")
    ap.add_argument("--no-float32", action="store_true", help="skip the float32 noise-floor run")
    ap.add_argument("--all", action="store_true", help="print every gradient, not only the worst 15")
    ap.add_argument("--threads", type=int, default=os.cpu_count())
    a = ap.parse_args(argv)
    torch.set_num_threads(a.threads)

    try:
        dump, meta = M.read_safetensors(a.dump)
        _, ck_meta = M.read_safetensors(a.checkpoint)
    except (OSError, ValueError) as e:
        print("check_dump: %s" % e)
        return 2
    warn = []
    if "config" in meta:
        cfg = M.make_config(meta["config"])
    elif "config" in ck_meta:
        cfg = M.make_config(ck_meta["config"])
        warn.append("dump metadata lacks 'config'; using the checkpoint's")
    else:
        name = meta.get("preset") or ck_meta.get("preset")
        if not name:
            print("check_dump: neither the dump nor the checkpoint names a config or preset")
            return 2
        cfg = M.stored_config({"preset": name})
        warn.append("no config JSON; using preset %r with corr_normalize %r (a stored config "
                    "without the field means 'none')" % (name, cfg["corr_normalize"]))
    switches = M.make_switches(meta_json(meta, "switches", M.DEFAULT_SWITCHES, warn))
    lambdas = M.make_lambdas(meta_json(meta, "lambdas", M.DEFAULT_LAMBDAS, warn))
    alpha1 = float(meta_json(meta, "alpha1", M.ALPHA1, warn))
    alpha2 = float(meta_json(meta, "alpha2", M.ALPHA2, warn))

    missing_in = [k for k in INPUTS if k not in dump]
    if missing_in:
        print("check_dump: the dump lacks %s" % ", ".join(missing_in))
        return 2
    try:
        params64, _, _ = M.load_checkpoint(a.checkpoint, cfg, dtype=torch.float64)
    except ValueError as e:
        print("check_dump: %s" % e)
        return 2
    print("dump %s (%s)" % (a.dump, meta.get("producer", "producer unknown")))
    print("config %s" % json.dumps(cfg))
    print("switches %s  lambdas %s  alpha1 %g  alpha2 %g" % (json.dumps(switches), json.dumps(lambdas), alpha1, alpha2))
    for w in warn:
        print("warning: " + w)
    img1, img2, raw1, raw2, p0 = (torch.from_numpy(dump[k].astype(np.float64)) for k in INPUTS)
    N, _, H, W = img1.shape
    print("batch %d, %dx%d, raw %dx%d, p0 %s" % (N, H, W, raw1.shape[-1], raw1.shape[-2],
                                                p0.numpy().astype(int).tolist()))

    override = None if a.no_dump_masks else M.masks_from_dump(dump)
    level_masks = [k for k in (override or {}) if k != "out"]
    if override is not None:
        print("substituting the dump's masks: %s" % (", ".join(str(k) for k in override) or "none present"))

    runs = {}
    books = {}
    dtypes = [("float64", torch.float64)] + ([] if a.no_float32 else [("float32", torch.float32)])
    for label, dt in dtypes:
        params = params64 if dt == torch.float64 else \
            {k: v.detach().to(dt).requires_grad_(True) for k, v in params64.items()}
        res, book = M.run_step(params, cfg, *(t.to(dt) for t in (img1, img2, raw1, raw2, p0)),
                               switches=switches, lambdas=lambdas, alpha1=alpha1, alpha2=alpha2,
                               mask_override=override)
        runs[label] = {k: v.detach().to(torch.float64).numpy() for k, v in res.items()}
        books[label] = book

    ref = runs["float64"]
    f32 = runs.get("float32")
    failures = []

    # ---- masks
    vmax = max(1.0, float(np.abs(ref["out.flow_f"]).max()), float(np.abs(ref["out.flow_b"]).max()))
    tie = a.tie_tol * vmax
    print("\n%-18s %9s %7s %13s %13s  %s" % ("mask", "pixels", "flips", "max|margin|", "min|margin|", "status"))
    for key, lg in books["float64"].log.items():
        name = "out.occ" if key == "out" else "out.occ.%s" % key
        status = "ok"
        if override is None or key not in override:
            status = "ours (not in dump)" if override is not None else "ours"
        elif lg["flips"] and lg["max_flip_margin"] > tie:
            status = "FAIL: flip beyond a near-tie (%.3g px > %.3g)" % (lg["max_flip_margin"], tie)
            failures.append(name)
        elif lg["flips"]:
            status = "ok (near-ties)"
        print("%-18s %9d %7d %13.3g %13.3g  %s" % (name, lg["pixels"], lg["flips"], lg["max_flip_margin"],
                                                  lg["min_abs_margin"], status))
    if override is not None and not level_masks and switches["refine"]:
        print("note: the dump has no per-level refinement masks; a near-tie there (small min|margin|) "
              "can spread into flows and gradients")

    # ---- tensors
    names = ["out.flow_f", "out.flow_b"] + ["loss." + t for t in M.LOSS_TERMS] + \
        ["grad." + k for k in M.param_shapes(cfg)]
    rows = []
    for name in names:
        tol = a.tol_out if name.startswith("out.") else a.tol_loss if name.startswith("loss.") else a.tol_grad
        b = ref[name]
        e32 = rel_err(f32[name], b) if f32 is not None else float("nan")
        if f32 is not None and a.floor_factor > 0:
            tol = max(tol, a.floor_factor * e32)
        if name not in dump:
            rows.append((name, float("inf"), e32, tol, "MISSING"))
            failures.append(name)
            continue
        da = dump[name]
        if tuple(da.shape) != tuple(b.shape) and da.size == b.size and name.startswith("loss."):
            da = da.reshape(b.shape)
        e = rel_err(da, b)
        if os.environ.get("CHECK_DUMP_CHANNELS") == name:  # per-input-channel error (diagnosis)
            d = np.abs(np.asarray(da, np.float64) - np.asarray(b, np.float64))
            ref_max = np.abs(np.asarray(b, np.float64)).max() + 1e-6
            per = d.reshape(d.shape[0], d.shape[1], -1).max(axis=(0, 2)) / ref_max
            top = np.argsort(per)[::-1][:12]
            print("%s: %d input channels; worst: %s" % (name, d.shape[1],
                  ", ".join("%d:%.2e" % (int(i), per[i]) for i in top)))
        ok = e <= tol
        if not ok:
            failures.append(name)
        rows.append((name, e, e32, tol, "ok" if ok else "FAIL"))

    print("\n%-36s %12s %12s %9s  %s" % ("tensor", "dump-vs-f64", "f32-vs-f64", "tol", "status"))
    fixed = [r for r in rows if not r[0].startswith("grad.")]
    grads = [r for r in rows if r[0].startswith("grad.")]
    shown = grads if a.all else sorted(grads, key=lambda r: -r[1])[:15]
    for r in fixed + shown:
        print("%-36s %12.3e %12.3e %9.1e  %s" % r)
    if not a.all and len(grads) > len(shown):
        print("... %d more gradients, all within tolerance unless listed as failures below (--all prints them)"
              % (len(grads) - len(shown)))
    worst = max(grads, key=lambda r: r[1])
    print("\nworst gradient: %s %.3e (float32 noise floor of the worst: %.3e)"
          % (worst[0], worst[1], max(r[2] for r in grads)))
    extra = sorted(k for k in dump if k.startswith("grad.") and k[5:] not in M.param_shapes(cfg))
    if extra:
        print("warning: the dump has gradients of unknown parameters: %s" % ", ".join(extra))
    if failures:
        print("FAIL: %d tensor(s): %s" % (len(failures), ", ".join(failures)))
        return 1
    print("PASS")
    return 0


if __name__ == "__main__":
    sys.exit(main())
