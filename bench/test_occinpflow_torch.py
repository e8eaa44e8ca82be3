"""Tests of the PyTorch reference step.  Run: /usr/bin/python3 -m unittest -v bench/test_occinpflow_torch.py
(from the repository root, or `cd bench && /usr/bin/python3 -m unittest -v`)."""

import os
import subprocess
import sys
import tempfile
import unittest

import torch
import torch.nn.functional as F

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import occinpflow_torch as M  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
# OCCFLOW_TEST_THREADS=1 keeps a core free on a busy machine
torch.set_num_threads(int(os.environ.get("OCCFLOW_TEST_THREADS", "2")))


class ParamCounts(unittest.TestCase):
    def test_paper_counts(self):
        g = M.param_groups(M.make_config("paper"))
        self.assertEqual(g["pyramid"], 1040744)
        self.assertEqual(g["reduce"], 16672)
        self.assertEqual(g["estimator"], 1165464)
        self.assertEqual(g["context"], 1131266)
        self.assertEqual(g["backbone"], 3354146)
        self.assertEqual(g["appflow"], 1953576)
        self.assertEqual(g["total"], 5307722)

    def test_names_and_oihw(self):
        shapes = M.param_shapes(M.make_config("paper"))
        self.assertEqual(shapes["pyramid.0.0.weight"], (16, 3, 3, 3))
        self.assertEqual(shapes["pyramid.5.1.weight"], (196, 196, 3, 3))
        self.assertEqual(shapes["reduce.0.weight"], (32, 196, 1, 1))
        self.assertEqual(shapes["reduce.4.weight"], (32, 32, 1, 1))
        self.assertEqual(shapes["estimator.0.weight"], (128, 115, 3, 3))
        self.assertEqual(shapes["estimator.predict.weight"], (2, 563, 3, 3))
        self.assertEqual(shapes["context.0.weight"], (128, 565, 3, 3))
        self.assertEqual(shapes["appflow.encoder.0.weight"], (32, 36, 3, 3))
        self.assertEqual(shapes["appflow.encoder.2.weight"], (64, 32, 3, 3))
        self.assertEqual(shapes["appflow.reduce.0.weight"], (32, 32, 1, 1))
        self.assertEqual(shapes["appflow.reduce.1.weight"], (32, 64, 1, 1))
        self.assertEqual(shapes["appflow.estimator.0.weight"], (128, 34, 3, 3))
        self.assertEqual(len(shapes), 2 * (12 + 5 + 6 + 7 + 4 + 2 + 6 + 7))

    def test_init_seeded(self):
        cfg = M.make_config("lite")
        a = M.init_params(cfg, 3)
        b = M.init_params(cfg, 3)
        c = M.init_params(cfg, 4)
        self.assertTrue(torch.equal(a["context.2.weight"], b["context.2.weight"]))
        self.assertFalse(torch.equal(a["context.2.weight"], c["context.2.weight"]))
        w = M.init_params(M.make_config("paper"), 0)["context.0.weight"].double()
        std = (2.0 / (1.01 * 565 * 9)) ** 0.5
        self.assertAlmostEqual(float(w.std()) / std, 1.0, delta=0.01)
        self.assertEqual(float(a["context.2.bias"].abs().sum()), 0.0)


class Primitives(unittest.TestCase):
    def test_sampler_values_match_grid_sample(self):
        g = torch.Generator().manual_seed(0)
        X = torch.randn(2, 3, 7, 9, generator=g, dtype=torch.float64)
        qx = torch.rand(2, 5, 6, generator=g, dtype=torch.float64) * 12 - 2
        qy = torch.rand(2, 5, 6, generator=g, dtype=torch.float64) * 10 - 2
        a = M.sample_bilinear(X, qx, qy)
        b = M.sample_grid(X, qx, qy)
        self.assertLess(float((a - b).abs().max()), 1e-12)

    def test_sampler_derivative_at_integers_is_forward_difference(self):
        X = torch.arange(20, dtype=torch.float64).pow(2).reshape(1, 1, 4, 5)
        qx = torch.tensor([[[2.0, 4.0, 0.0]]], dtype=torch.float64, requires_grad=True)
        qy = torch.tensor([[[1.0, 3.0, 0.0]]], dtype=torch.float64, requires_grad=True)
        M.sample_bilinear(X, qx, qy).sum().backward()
        Xn = X[0, 0]
        # (2,1): X[1,3]-X[1,2] along x, X[2,2]-X[1,2] along y
        self.assertEqual(float(qx.grad[0, 0, 0]), float(Xn[1, 3] - Xn[1, 2]))
        self.assertEqual(float(qy.grad[0, 0, 0]), float(Xn[2, 2] - Xn[1, 2]))
        # (4,3) is the last pixel: the outside neighbour contributes 0
        self.assertEqual(float(qx.grad[0, 0, 1]), float(0 - Xn[3, 4]))
        self.assertEqual(float(qy.grad[0, 0, 1]), float(0 - Xn[3, 4]))
        self.assertEqual(float(qx.grad[0, 0, 2]), float(Xn[0, 1] - Xn[0, 0]))

    def test_sampler_zero_padding(self):
        X = torch.ones(1, 1, 3, 3, dtype=torch.float64)
        qx = torch.tensor([[[-0.5, 2.5, -1.0, 1.0]]], dtype=torch.float64)
        qy = torch.tensor([[[1.0, 1.0, 1.0, 1.0]]], dtype=torch.float64)
        v = M.sample_bilinear(X, qx, qy)[0, 0, 0].tolist()
        self.assertEqual(v, [0.5, 0.5, 0.0, 1.0])

    def test_lrelu_and_abs_kinks(self):
        x = torch.tensor([0.0, -1.0, 2.0], dtype=torch.float64, requires_grad=True)
        M.lrelu(x).sum().backward()
        self.assertEqual(x.grad.tolist(), [0.1, 0.1, 1.0])
        x = torch.tensor([0.0], requires_grad=True)
        M.psi(x).sum().backward()
        self.assertEqual(float(x.grad), 0.0)

    def test_correlation(self):
        g = torch.Generator().manual_seed(1)
        Fa = torch.randn(2, 5, 6, 7, generator=g, dtype=torch.float64, requires_grad=True)
        Fw = torch.randn(2, 5, 6, 7, generator=g, dtype=torch.float64, requires_grad=True)
        a = M.correlation(Fa, Fw, 2)
        b = M.correlation_naive(Fa, Fw, 2)
        self.assertLess(float((a - b).abs().max()), 1e-12)
        # index j = (dy + r)(2r + 1) + (dx + r): channel for (dx, dy) = (1, -2) at p = (3, 4)
        j = (-2 + 2) * 5 + (1 + 2)
        ref = float((Fa[0, :, 4, 3] * Fw[0, :, 2, 4]).sum() / 5)
        self.assertAlmostEqual(float(a[0, j, 4, 3]), ref, places=12)
        self.assertEqual(float(a[0, 0, 0, 0]), 0.0)   # (dx, dy) = (-2, -2) at p = (0, 0): outside
        self.assertTrue(torch.autograd.gradcheck(lambda x, y: M.correlation(x, y, 2), (Fa, Fw)))

    def test_census_conv_matches_loop(self):
        g = torch.Generator().manual_seed(2)
        img = torch.rand(1, 3, 9, 10, generator=g, dtype=torch.float64)
        t = M.census_t(img)
        grey = (0.2989 * img[:, 0] + 0.5870 * img[:, 1] + 0.1140 * img[:, 2])[0] * 255
        for (y, x) in [(0, 0), (4, 5), (8, 9)]:
            for dy in range(-3, 4):
                for dx in range(-3, 4):
                    yy, xx = y + dy, x + dx
                    nb = float(grey[yy, xx]) if 0 <= yy < 9 and 0 <= xx < 10 else 0.0
                    d = nb - float(grey[y, x])
                    self.assertAlmostEqual(float(t[0, (dy + 3) * 7 + dx + 3, y, x]),
                                           d / (0.81 + d * d) ** 0.5, places=10)

    def test_appflow_odd_size(self):
        cfg = M.make_config("lite")
        P = M.init_params(cfg, 0, requires_grad=False)
        x = torch.rand(2, 36, 5, 5)
        self.assertEqual(tuple(M.appflow_net(P, cfg, x).shape), (2, 2, 5, 5))

    def test_up_flow_values(self):
        V = torch.ones(1, 2, 3, 3)
        U = M.up_flow(V, 2, 5, 5)
        self.assertEqual(tuple(U.shape), (1, 2, 5, 5))
        self.assertTrue(torch.allclose(U, torch.full_like(U, 2.0)))


def _corr_normalize_naive(Fa, Fw, mode):
    """SPEC section 2.2 step 3 written out per sample in Python doubles."""
    if mode == "none":
        return Fa.clone(), Fw.clone()
    a = Fa.detach().double().clone()
    b = Fw.detach().double().clone()
    for n in range(a.shape[0]):
        vals = a[n].flatten().tolist() + b[n].flatten().tolist()
        mu = sum(vals) / len(vals)
        var = sum((v - mu) ** 2 for v in vals) / len(vals)
        sd = (var + 1e-6) ** 0.5
        a[n] = (a[n] - mu) / sd
        b[n] = (b[n] - mu) / sd
    return a, b


class CorrNormalize(unittest.TestCase):
    """SPEC section 2.2 step 3: `corr_normalize` moments / none."""

    def _feats(self, B=3, C=4, h=5, w=6, seed=7):
        g = torch.Generator().manual_seed(seed)
        Fa = torch.randn(B, C, h, w, generator=g, dtype=torch.float64) * 2.5 + 1.5
        Fw = torch.randn(B, C, h, w, generator=g, dtype=torch.float64) * 0.7 - 0.3
        Fw[:, :, :, -2:] = 0.0          # zero-padded pixels of a warp count in the moments
        Fa[1] *= 10.0                   # a sample with other moments: per-sample statistics
        return Fa, Fw

    def test_values_match_naive(self):
        Fa, Fw = self._feats()
        for mode in ("moments", "none"):
            a, b = M.corr_normalize(Fa, Fw, mode)
            ra, rb = _corr_normalize_naive(Fa, Fw, mode)
            self.assertLess(float((a - ra).abs().max()), 1e-12, mode)
            self.assertLess(float((b - rb).abs().max()), 1e-12, mode)
        a, b = M.corr_normalize(Fa, Fw, "moments")
        both = torch.cat([a.flatten(1), b.flatten(1)], 1)
        self.assertLess(float(both.mean(1).abs().max()), 1e-12)
        self.assertLess(float((both.var(1, unbiased=False) - 1).abs().max()), 1e-5)
        # the moments are of Fa and Fw together: Fa alone is not centred
        self.assertGreater(float(a.flatten(1).mean(1).abs().min()), 0.1)
        # float32 follows the double result
        a32, b32 = M.corr_normalize(Fa.float(), Fw.float(), "moments")
        self.assertLess(float((a32.double() - a).abs().max()), 1e-5)

    def test_constant_features_use_eps(self):
        Fa = torch.full((1, 2, 3, 3), 4.0, dtype=torch.float64)
        a, b = M.corr_normalize(Fa, Fa.clone(), "moments")
        self.assertEqual(float(a.abs().max()), 0.0)
        Fw = Fa.clone()
        Fw[0, 0, 0, 0] = 4.0 + 1e-3     # var ~ 5e-8, below eps: eps dominates
        a, b = M.corr_normalize(Fa, Fw, "moments")
        ra, rb = _corr_normalize_naive(Fa, Fw, "moments")
        self.assertLess(float((b - rb).abs().max()), 1e-9)

    def test_gradcheck(self):
        Fa, Fw = self._feats(B=2, C=2, h=3, w=4)
        Fa.requires_grad_(True)
        Fw.requires_grad_(True)
        for mode in ("moments", "none"):
            self.assertTrue(torch.autograd.gradcheck(
                lambda x, y: M.corr_normalize(x, y, mode), (Fa, Fw)), mode)
            # through the correlation (r = 1), as the network uses it
            self.assertTrue(torch.autograd.gradcheck(
                lambda x, y: M.correlation(*M.corr_normalize(x, y, mode), 1), (Fa, Fw)), mode)

    def test_config_field(self):
        for preset in ("paper", "lite"):
            self.assertEqual(M.make_config(preset)["corr_normalize"], "moments")
        cfg = dict(M.make_config("lite"))
        del cfg["corr_normalize"]
        self.assertEqual(M.make_config(cfg)["corr_normalize"], "none")        # stored, no field
        self.assertEqual(M.make_config(json_dumps(cfg))["corr_normalize"], "none")
        cfg["corr_normalize"] = "moments"
        self.assertEqual(M.make_config(cfg)["corr_normalize"], "moments")
        cfg["corr_normalize"] = "layer"
        with self.assertRaises(ValueError):
            M.make_config(cfg)
        with self.assertRaises(ValueError):
            M.corr_normalize(torch.zeros(1, 1, 1, 1), torch.zeros(1, 1, 1, 1), "layer")
        self.assertEqual(M.stored_config({"preset": "lite"})["corr_normalize"], "none")
        self.assertEqual(M.stored_config({"preset": "lite", "corr_normalize": "moments"})
                         ["corr_normalize"], "moments")
        self.assertIsNone(M.stored_config({}))

    def test_checkpoint_and_dump_metadata(self):
        cfg = M.make_config("lite")
        P = M.init_params(cfg, 0, requires_grad=False)
        with tempfile.TemporaryDirectory() as tmp:
            path = os.path.join(tmp, "c.safetensors")
            for mode in ("moments", "none"):
                c = dict(cfg, corr_normalize=mode)
                M.save_checkpoint(path, P, c, preset="lite")
                _, got, meta = M.load_checkpoint(path)
                self.assertEqual(got["corr_normalize"], mode)
                self.assertEqual(json_loads(meta["config"])["corr_normalize"], mode)
                dm = M.dump_metadata(c, "lite", M.make_switches(), M.make_lambdas(), 0.05, 0.5, "t")
                self.assertEqual(M.stored_config(dm)["corr_normalize"], mode)
            # a checkpoint written before the field existed
            old = {k: v for k, v in cfg.items() if k != "corr_normalize"}
            M.write_safetensors(path, {k: v for k, v in P.items()},
                                {"config": json_dumps(old), "preset": "lite"})
            self.assertEqual(M.load_checkpoint(path)[1]["corr_normalize"], "none")
            M.write_safetensors(path, {k: v for k, v in P.items()}, {"preset": "lite"})
            self.assertEqual(M.load_checkpoint(path)[1]["corr_normalize"], "none")

    def test_forward_normalises_before_every_correlation(self):
        cfg = M.make_config("lite")
        P = M.init_params(cfg, 0, dtype=torch.float64, requires_grad=False)
        ins = _inputs(1, 64)
        seen = []
        orig = M.correlation

        def spy(a, b, r):
            seen.append(torch.cat([a.flatten(1), b.flatten(1)], 1))
            return orig(a, b, r)

        flows = {}
        try:
            M.correlation = spy
            for mode in ("moments", "none"):
                seen.clear()
                c = dict(cfg, corr_normalize=mode)
                flows[mode] = M.forward(P, c, ins[0], ins[1], "refine=0,inpainting=0")["flow"]
                self.assertEqual(len(seen), 5)
                for x in seen:
                    if mode == "moments":
                        self.assertLess(float(x.mean(1).abs().max()), 1e-9)
                        # var / (var + 1e-6): the deepest features at init have var ~ 1e-3
                        self.assertLess(float((x.var(1, unbiased=False) - 1).abs().max()), 1e-2)
                    else:   # raw LReLU features: positive mean, not unit variance
                        self.assertGreater(float(x.mean(1).min()), 0.0)
        finally:
            M.correlation = orig
        self.assertGreater(float((flows["moments"] - flows["none"]).abs().max()), 1e-6)


def json_dumps(x):
    import json
    return json.dumps(x)


def json_loads(x):
    import json
    return json.loads(x)


def _inputs(N, H, margin=8, seed=1, dtype=torch.float64):
    g = torch.Generator().manual_seed(seed)
    raw1 = torch.rand(N, 3, H + 2 * margin, H + 2 * margin, generator=g, dtype=dtype)
    raw2 = torch.rand(N, 3, H + 2 * margin, H + 2 * margin, generator=g, dtype=dtype)
    p0 = torch.full((N, 2), float(margin), dtype=dtype)
    return (raw1[:, :, margin:margin + H, margin:margin + H],
            raw2[:, :, margin:margin + H, margin:margin + H], raw1, raw2, p0)


class Step(unittest.TestCase):
    def test_directional_derivative_float64(self):
        """Autograd of the whole step vs a central difference along a random direction in
        parameter space, masks held fixed (they carry no gradient by SPEC)."""
        cfg = M.make_config("lite")
        P = M.init_params(cfg, 0, dtype=torch.float64)
        ins = _inputs(1, 64)
        r = M.step_forward(P, cfg, *ins)
        r["loss"]["total"].backward()
        masks = dict(r["masks"].masks)
        g = torch.Generator().manual_seed(5)
        d = {k: torch.randn(v.shape, generator=g, dtype=torch.float64) for k, v in P.items()}
        dot = sum(float((P[k].grad * d[k]).sum()) for k in P)
        eps = 1e-8   # the step is piecewise smooth (LReLU, floor, abs): kinks need a small eps

        def at(s):
            Q = {k: (P[k].detach() + s * d[k]) for k in P}
            with torch.no_grad():
                return float(M.step_forward(Q, cfg, *ins, mask_override=masks)["loss"]["total"])

        fd = (at(eps) - at(-eps)) / (2 * eps)
        self.assertLess(abs(fd - dot), 1e-5 * max(1.0, abs(dot)), (fd, dot))

    def test_switch_effects(self):
        cfg = M.make_config("lite")
        P = M.init_params(cfg, 0, dtype=torch.float64, requires_grad=False)
        ins = _inputs(1, 64)
        off = M.step_forward(P, cfg, *ins, switches="refine=0,inpainting=0")
        self.assertEqual(off["out"]["levels"], [])
        self.assertEqual(float(off["loss"]["inpaint"]), 0.0)
        on = M.step_forward(P, cfg, *ins)
        self.assertEqual(len(on["out"]["levels"]), 5)
        tot = on["loss"]
        ref = tot["photo"] + 0.01 * tot["census"] + tot["inpaint"] + 0.05 * tot["smooth"]
        self.assertAlmostEqual(float(tot["total"]), float(ref), places=12)


    def test_coarse_level_term(self):
        """lambdas["coarse_level"] (twin only, bench/torch_adapt_probe.py): 0 is SPEC's total;
        w > 0 adds w times the coarse levels' terms on the average-pooled frames, which are
        computed here again from the decoded flows."""
        cfg = M.make_config("lite")
        P = M.init_params(cfg, 0, dtype=torch.float64, requires_grad=False)
        ins = _inputs(1, 128)
        sw = "refine=0,inpainting=0"
        spec = M.step_forward(P, cfg, *ins, switches=sw)["loss"]
        zero = M.step_forward(P, cfg, *ins, switches=sw, lambdas=M.make_lambdas({"coarse_level": 0.0}))["loss"]
        self.assertEqual(float(spec["total"]), float(zero["total"]))
        r = M.step_forward(P, cfg, *ins, switches=sw, lambdas=M.make_lambdas({"coarse_level": 0.5}))
        self.assertAlmostEqual(float(r["loss"]["total"]),
                               float(spec["total"]) + 0.5 * float(r["loss"]["coarse_level"]),
                               places=12)
        Ia = torch.cat([ins[0], ins[1]], 0)
        want = 0.0
        for Vl in r["out"]["decoded"][:-1]:
            h, w = Vl.shape[-2:]
            I = F.avg_pool2d(Ia, 128 // h)
            Iw = M.warp(torch.cat([I[1:], I[:1]], 0), Vl)
            ys, xs = torch.meshgrid(torch.arange(h, dtype=torch.float64),
                                    torch.arange(w, dtype=torch.float64), indexing="ij")
            qx, qy = xs + Vl[:, 0], ys + Vl[:, 1]
            valid = ((qx >= 0) & (qx <= w - 1) & (qy >= 0) & (qy <= h - 1)).unsqueeze(1).double()
            want += float(M.norm_sum(valid, M.psi(I - Iw).mean(1, keepdim=True)))
            if h > 6:
                want += 0.01 * float(M.norm_sum(valid * M.border_mask(h, w, 3, torch.float64),
                                                M.census_error(I, Iw)))
        self.assertAlmostEqual(float(r["loss"]["coarse_level"]), want, places=10)


class DumpRoundTrip(unittest.TestCase):
    def test_make_then_check(self):
        with tempfile.TemporaryDirectory() as tmp:
            dump = os.path.join(tmp, "d.safetensors")
            ckpt = os.path.join(tmp, "c.safetensors")
            subprocess.run([sys.executable, os.path.join(HERE, "make_dump.py"), "--preset", "lite",
                            "--batch", "1", "--size", "64x64", "--dump", dump, "--checkpoint", ckpt],
                           check=True, stdout=subprocess.DEVNULL)
            res = subprocess.run([sys.executable, os.path.join(HERE, "check_dump.py"), dump, ckpt],
                                 stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
            self.assertEqual(res.returncode, 0, res.stdout)
            # a corrupted gradient must fail the check
            tensors, meta = M.read_safetensors(dump)
            tensors = dict(tensors)
            tensors["grad.context.3.weight"] = tensors["grad.context.3.weight"] * 1.01
            M.write_safetensors(dump, tensors, meta)
            res = subprocess.run([sys.executable, os.path.join(HERE, "check_dump.py"), dump, ckpt],
                                 stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
            self.assertEqual(res.returncode, 1, res.stdout)
            self.assertIn("grad.context.3.weight", res.stdout)


if __name__ == "__main__":
    unittest.main()
