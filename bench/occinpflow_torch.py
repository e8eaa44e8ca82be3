"""Independent PyTorch implementation of one OccInpFlow training step (../shared/SPEC.md).

Used as the CPU baseline of `bench/torch_step.py` and as the reference that
`bench/check_dump.py` recomputes C++ step dumps with.  Nothing in the product depends on it.

Design:
  * the model is functional: a dict `params` maps the SPEC section 8 names
    (`pyramid.0.0.weight`, ...) to tensors (conv weights OIHW), so checkpoints load 1:1;
  * both directions run as one batch of 2N: first half (F1, F2), second half (F2, F1);
  * bilinear sampling is our own floor/gather sampler in pixel coordinates, so autograd
    follows the SPEC section 1 derivative conventions exactly (forward difference at
    integer positions, zero padding); `sampler="grid"` swaps in grid_sample (same values,
    gradients differ only at exact integer positions) for benchmarking;
  * occlusion masks are computed without gradient and can be overridden from a dump
    (`mask_override`), which check_dump.py uses where float32/float64 near-ties flip.

Only torch and the standard library are used (Debian python3-torch 1.13).
"""

import json
import math
import struct

import numpy as np
import torch
import torch.nn.functional as F

# --------------------------------------------------------------------------------------
# configuration
# --------------------------------------------------------------------------------------

PRESETS = {
    "paper": {
        "pyramid_channels": [16, 32, 64, 96, 128, 196],
        "nc": 32,
        "search_radius": 4,
        "estimator_widths": [128, 128, 96, 64, 32],
        "context_widths": [128, 128, 128, 96, 64, 32],
        "context_dilations": [1, 2, 4, 8, 16, 1],
        "appflow_encoder": [32, 64],
        "appflow_reduce": 32,
        "appflow_estimator": [128, 128, 96, 64, 32],
        "appflow_context": [128, 128, 128, 96, 64, 32],
        "final_refine": True,
        "corr_normalize": "moments",
    },
    "lite": {
        "pyramid_channels": [16, 32, 48, 64, 96, 128],
        "nc": 32,
        "search_radius": 4,
        "estimator_widths": [64, 64, 48, 32, 16],
        "context_widths": [64, 64, 64, 48, 32, 16],
        "context_dilations": [1, 2, 4, 8, 16, 1],
        "appflow_encoder": [16, 32],
        "appflow_reduce": 32,
        "appflow_estimator": [32, 32, 24, 16, 8],
        "appflow_context": [32, 32, 32, 24, 16, 8],
        "final_refine": False,
        "corr_normalize": "moments",
    },
}

CONFIG_KEYS = list(PRESETS["paper"].keys())
CORR_NORMALIZE = ("moments", "none")   # SPEC section 2.2 step 3
CORR_NORM_EPS = 1e-6

DEFAULT_SWITCHES = {"refine": True, "bdw": True, "exclude_occlusion": True, "inpainting": True}
DEFAULT_LAMBDAS = {"photo": 1.0, "census": 0.01, "inpaint": 1.0, "smooth": 0.05}
ALPHA1 = 0.05
ALPHA2 = 0.5
LRELU_SLOPE = 0.1
NUM_LEVELS = 6      # pyramid levels l = 1..6
NUM_DECODED = 5     # decoded levels i = 0..4 (l = 6 - i)


def make_config(preset_or_cfg):
    """A full config dict from a preset name, a (partial) dict or a JSON string.

    A dict is completed from the `paper` defaults only for `appflow_reduce` (32, the SPEC
    section 2.4 constant) and `context_dilations`, and `corr_normalize` defaults to "none"
    (SPEC section 2.2 step 3: a stored config without the field predates it); every other
    field is required.  Presets use "moments"."""
    if isinstance(preset_or_cfg, str):
        s = preset_or_cfg.strip()
        if s.startswith("{"):
            preset_or_cfg = json.loads(s)
        else:
            if s not in PRESETS:
                raise ValueError("unknown preset %r (have %s)" % (s, ", ".join(PRESETS)))
            return json.loads(json.dumps(PRESETS[s]))
    cfg = dict(preset_or_cfg)
    cfg.setdefault("appflow_reduce", 32)
    cfg.setdefault("context_dilations", [1, 2, 4, 8, 16, 1])
    cfg.setdefault("corr_normalize", "none")
    missing = [k for k in CONFIG_KEYS if k not in cfg]
    if missing:
        raise ValueError("config lacks %s" % ", ".join(missing))
    if len(cfg["pyramid_channels"]) != NUM_LEVELS:
        raise ValueError("pyramid_channels needs 6 entries")
    if len(cfg["context_widths"]) != len(cfg["context_dilations"]):
        raise ValueError("context_widths and context_dilations differ in length")
    if len(cfg["appflow_context"]) != len(cfg["context_dilations"]):
        raise ValueError("appflow_context and context_dilations differ in length")
    cfg["final_refine"] = bool(cfg["final_refine"])
    if cfg["corr_normalize"] not in CORR_NORMALIZE:
        raise ValueError("corr_normalize %r is not one of %s"
                         % (cfg["corr_normalize"], ", ".join(CORR_NORMALIZE)))
    return {k: cfg[k] for k in CONFIG_KEYS}


def stored_config(meta):
    """The model config a checkpoint's or dump's `__metadata__` names: its `config` JSON
    (completed by make_config, so a config without `corr_normalize` means "none"), else its
    `preset` name.  A preset name alone is stored metadata without the field too, so it
    also gets corr_normalize "none" (SPEC section 2.2 step 3) unless the metadata carries a
    `corr_normalize` entry of its own.  None when the metadata names neither."""
    if "config" in meta:
        return make_config(meta["config"])
    if meta.get("preset"):
        cfg = make_config(meta["preset"])
        cfg["corr_normalize"] = meta.get("corr_normalize", "none")
        return make_config(cfg)
    return None


def make_switches(s=None):
    out = dict(DEFAULT_SWITCHES)
    if s:
        if isinstance(s, str):
            s = json.loads(s) if s.strip().startswith("{") else parse_kv(s)
        for k, v in s.items():
            if k not in out:
                raise ValueError("unknown switch %r" % k)
            out[k] = bool(int(v)) if isinstance(v, str) else bool(v)
    return out


# Not SPEC, and absent from DEFAULT_LAMBDAS: the edge weighting of L_s (occflow's
# `lambdas.smooth_edge`), the multi-scale term's weight (`lambdas.multiscale`) and, in the
# twin alone (a research probe, bench/torch_adapt_probe.py), the weight of the coarse levels'
# terms at their own resolution (`coarse_level`); 0 or absent keeps SPEC's loss.
OPTIONAL_LAMBDAS = ("smooth_edge", "multiscale", "coarse_level")


def make_lambdas(s=None):
    out = dict(DEFAULT_LAMBDAS)
    if s:
        if isinstance(s, str):
            s = json.loads(s)
        for k, v in s.items():
            if k not in out and k not in OPTIONAL_LAMBDAS:
                raise ValueError("unknown lambda %r" % k)
            out[k] = float(v)
    return out


def parse_kv(s):
    """'bdw=1,refine=0' -> {'bdw': '1', 'refine': '0'}"""
    out = {}
    for part in s.split(","):
        part = part.strip()
        if not part:
            continue
        k, _, v = part.partition("=")
        out[k.strip()] = v.strip() if v else "1"
    return out


# --------------------------------------------------------------------------------------
# parameters
# --------------------------------------------------------------------------------------

def conv_specs(cfg):
    """Ordered list of (name, cin, cout, k) for every conv, names as SPEC section 8."""
    specs = []
    pc = cfg["pyramid_channels"]
    cin = 3
    for l in range(NUM_LEVELS):
        specs.append(("pyramid.%d.0" % l, cin, pc[l], 3))
        specs.append(("pyramid.%d.1" % l, pc[l], pc[l], 3))
        cin = pc[l]
    nc = cfg["nc"]
    for i in range(NUM_DECODED):
        specs.append(("reduce.%d" % i, pc[NUM_LEVELS - 1 - i], nc, 1))
    ncorr = (2 * cfg["search_radius"] + 1) ** 2
    x5 = _dense_specs(specs, "estimator", ncorr + nc + 2, cfg["estimator_widths"])
    _context_specs(specs, "context", x5 + 2, cfg["context_widths"])
    enc = cfg["appflow_encoder"]
    specs.append(("appflow.encoder.0", nc + 3 + 1, enc[0], 3))
    specs.append(("appflow.encoder.1", enc[0], enc[0], 3))
    specs.append(("appflow.encoder.2", enc[0], enc[1], 3))
    specs.append(("appflow.encoder.3", enc[1], enc[1], 3))
    g = cfg["appflow_reduce"]
    specs.append(("appflow.reduce.0", enc[0], g, 1))
    specs.append(("appflow.reduce.1", enc[1], g, 1))
    y5 = _dense_specs(specs, "appflow.estimator", g + 2, cfg["appflow_estimator"])
    _context_specs(specs, "appflow.context", y5 + 2, cfg["appflow_context"])
    return specs


def _dense_specs(specs, prefix, cin, widths):
    c = cin
    for t, w in enumerate(widths):
        specs.append(("%s.%d" % (prefix, t), c, w, 3))
        c += w
    specs.append(("%s.predict" % prefix, c, 2, 3))
    return c


def _context_specs(specs, prefix, cin, widths):
    c = cin
    for t, w in enumerate(widths):
        specs.append(("%s.%d" % (prefix, t), c, w, 3))
        c = w
    specs.append(("%s.predict" % prefix, c, 2, 3))


def param_shapes(cfg):
    out = {}
    for name, cin, cout, k in conv_specs(cfg):
        out[name + ".weight"] = (cout, cin, k, k)
        out[name + ".bias"] = (cout,)
    return out


def param_groups(cfg):
    """Parameter count per SPEC section 2.5 group."""
    groups = {"pyramid": 0, "reduce": 0, "estimator": 0, "context": 0, "appflow": 0}
    for name, shape in param_shapes(cfg).items():
        groups[name.split(".")[0]] += int(np.prod(shape))
    groups["backbone"] = sum(groups[g] for g in ("pyramid", "reduce", "estimator", "context"))
    groups["total"] = groups["backbone"] + groups["appflow"]
    return groups


def init_params(cfg, seed=0, dtype=torch.float32, requires_grad=True):
    """Kaiming-normal (fan-in, LReLU slope 0.1) weights, zero biases, seeded."""
    gen = torch.Generator().manual_seed(int(seed))
    params = {}
    for name, cin, cout, k in conv_specs(cfg):
        fan_in = cin * k * k
        std = math.sqrt(2.0 / ((1.0 + LRELU_SLOPE ** 2) * fan_in))
        w = torch.randn((cout, cin, k, k), generator=gen, dtype=torch.float64) * std
        params[name + ".weight"] = w.to(dtype).requires_grad_(requires_grad)
        params[name + ".bias"] = torch.zeros(cout, dtype=dtype).requires_grad_(requires_grad)
    return params


# --------------------------------------------------------------------------------------
# primitive ops
# --------------------------------------------------------------------------------------

def lrelu(x):
    # torch's leaky_relu backward is (x > 0 ? 1 : slope): LReLU'(0) = 0.1 as SPEC asks.
    return F.leaky_relu(x, LRELU_SLOPE)


def conv(params, name, x, stride=1, dilation=1):
    w = params[name + ".weight"]
    k = w.shape[-1]
    return F.conv2d(x, w, params[name + ".bias"], stride=stride,
                    padding=dilation * (k - 1) // 2, dilation=dilation)


def sample_bilinear(X, qx, qy):
    """S(X, q) of SPEC section 1 in pixel coordinates.

    X: B x C x H x W; qx, qy: B x Hq x Wq positions.  x0 = floor(qx), fraction qx - x0,
    neighbours outside the tensor contribute 0.  Autograd: floor has zero derivative, so
    d/dqx at an integer position is the forward difference X[x0 + 1] - X[x0]."""
    B, C, H, W = X.shape
    Hq, Wq = qx.shape[-2:]
    x0 = torch.floor(qx)
    y0 = torch.floor(qy)
    fx = (qx - x0).unsqueeze(1)
    fy = (qy - y0).unsqueeze(1)
    x0 = x0.long()
    y0 = y0.long()
    x1 = x0 + 1
    y1 = y0 + 1
    Xf = X.reshape(B, C, H * W)

    def tap(xi, yi):
        ok = ((xi >= 0) & (xi <= W - 1) & (yi >= 0) & (yi <= H - 1))
        idx = (yi.clamp(0, H - 1) * W + xi.clamp(0, W - 1)).reshape(B, 1, Hq * Wq)
        v = torch.gather(Xf, 2, idx.expand(B, C, Hq * Wq)).reshape(B, C, Hq, Wq)
        return v * ok.unsqueeze(1).to(X.dtype)

    v00 = tap(x0, y0)
    v10 = tap(x1, y0)
    v01 = tap(x0, y1)
    v11 = tap(x1, y1)
    top = v00 + fx * (v10 - v00)
    bot = v01 + fx * (v11 - v01)
    return top + fy * (bot - top)


def sample_grid(X, qx, qy):
    """Same values as sample_bilinear via grid_sample (benchmark path)."""
    B, C, H, W = X.shape
    gx = qx * (2.0 / max(W - 1, 1)) - 1.0
    gy = qy * (2.0 / max(H - 1, 1)) - 1.0
    g = torch.stack([gx, gy], dim=-1)
    return F.grid_sample(X, g, mode="bilinear", padding_mode="zeros", align_corners=True)


SAMPLERS = {"spec": sample_bilinear, "grid": sample_grid}


def pixel_grid(h, w, dtype, device=None):
    ys, xs = torch.meshgrid(torch.arange(h, dtype=dtype, device=device),
                            torch.arange(w, dtype=dtype, device=device), indexing="ij")
    return xs, ys


def warp(X, V, sampler=sample_bilinear):
    """W(X, V)(p) = S(X, p + V(p))."""
    h, w = V.shape[-2:]
    xs, ys = pixel_grid(h, w, V.dtype, V.device)
    return sampler(X, xs + V[:, 0], ys + V[:, 1])


def resize(X, h, w):
    return F.interpolate(X, size=(h, w), mode="bilinear", align_corners=False)


def up_flow(V, factor, h=None, w=None):
    """up2 / up4: resize by `factor` (values x factor); optionally crop to h x w."""
    H, W = V.shape[-2:]
    U = F.interpolate(V, size=(H * factor, W * factor), mode="bilinear",
                      align_corners=False) * factor
    if h is not None:
        U = U[:, :, :h, :w]
    return U


class _Correlation(torch.autograd.Function):
    """Correlation with an explicit backward: autograd through 81 slices of a padded
    tensor would allocate and fill a full-size zero tensor per slice."""

    @staticmethod
    def forward(ctx, Fa, Fw, r):
        B, C, H, W = Fa.shape
        P = F.pad(Fw, (r, r, r, r))
        out = Fa.new_empty((B, (2 * r + 1) ** 2, H, W))
        j = 0
        for dy in range(2 * r + 1):
            for dx in range(2 * r + 1):
                torch.sum(Fa * P[:, :, dy:dy + H, dx:dx + W], 1, out=out[:, j])
                j += 1
        out.mul_(1.0 / C)
        ctx.save_for_backward(Fa, P)
        ctx.r = r
        return out

    @staticmethod
    def backward(ctx, g):
        Fa, P = ctx.saved_tensors
        r = ctx.r
        B, C, H, W = Fa.shape
        g = g * (1.0 / C)
        gFa = torch.zeros_like(Fa)
        gP = torch.zeros_like(P)
        j = 0
        for dy in range(2 * r + 1):
            for dx in range(2 * r + 1):
                gj = g[:, j:j + 1]
                gFa.addcmul_(gj, P[:, :, dy:dy + H, dx:dx + W])
                gP[:, :, dy:dy + H, dx:dx + W].addcmul_(gj, Fa)
                j += 1
        return gFa, gP[:, :, r:r + H, r:r + W], None


def correlation(Fa, Fw, r):
    """Phi(p, j) = (1/C) sum_c Fa(c,p) Fw(c, p + (dx, dy)), j = (dy+r)(2r+1)+(dx+r), zero
    outside; no activation here."""
    return _Correlation.apply(Fa, Fw, r)


def corr_normalize(Fa, Fw, mode):
    """SPEC section 2.2 step 3 normalisation before the correlation.

    "moments": per sample b of the batch, mu and var are the mean and population variance
    of all 2*C*h*w values of Fa[b] and Fw[b] together (Fw after warping, zero-padded pixels
    included); both are mapped to (x - mu) / sqrt(var + 1e-6).  Plain autograd, so the
    gradients flow through mu and var.  "none": identity."""
    if mode == "none":
        return Fa, Fw
    if mode != "moments":
        raise ValueError("corr_normalize %r is not one of %s" % (mode, ", ".join(CORR_NORMALIZE)))
    B = Fa.shape[0]
    both = torch.cat([Fa.reshape(B, -1), Fw.reshape(B, -1)], 1)
    mu = both.mean(1)
    var = ((both - mu[:, None]) ** 2).mean(1)
    shape = (B,) + (1,) * (Fa.dim() - 1)
    mu = mu.view(shape)
    inv = torch.rsqrt(var + CORR_NORM_EPS).view(shape)
    return (Fa - mu) * inv, (Fw - mu) * inv


def correlation_naive(Fa, Fw, r):
    """The same through plain autograd (used by the tests)."""
    B, C, H, W = Fa.shape
    P = F.pad(Fw, (r, r, r, r))
    out = []
    for dy in range(-r, r + 1):
        rows = P[:, :, dy + r:dy + r + H, :]
        for dx in range(-r, r + 1):
            out.append((Fa * rows[:, :, :, dx + r:dx + r + W]).sum(1))
    return torch.stack(out, 1) / C


def swap_halves(x):
    n = x.shape[0] // 2
    return torch.cat([x[n:], x[:n]], 0)


def norm2(V):
    return torch.sqrt(V[:, 0:1] ** 2 + V[:, 1:2] ** 2)


def occ_margin(V, Vo, sampler=sample_bilinear, alpha1=ALPHA1, alpha2=ALPHA2):
    """lhs - rhs of the SPEC section 3 check for V with the other direction's flow Vo
    (no gradient).  Mask = margin > 0."""
    with torch.no_grad():
        Vow = warp(Vo, V, sampler)
        return norm2(V + Vow) - (alpha1 * (norm2(V) + norm2(Vow)) + alpha2)


class MaskBook:
    """Computes occlusion masks and optionally substitutes given ones.

    `override`: dict key -> tensor (2N x 1 x h x w, [M_f; M_b]) or None.  Keys: decoded
    level i = 0..4, "final" (full-resolution refinement), "out" (the output-flow masks used
    by the losses).  Every mask computed is logged with its flip count against the
    override so a checker can say where float32 and float64 disagree."""

    def __init__(self, alpha1=ALPHA1, alpha2=ALPHA2, override=None, sampler=sample_bilinear):
        self.alpha1 = alpha1
        self.alpha2 = alpha2
        self.override = override or {}
        self.sampler = sampler
        self.log = {}
        self.masks = {}

    def mask(self, key, V):
        """V = [V_f; V_b] (2N batch) -> [M_f; M_b] as V's dtype, no gradient."""
        margin = occ_margin(V.detach(), swap_halves(V.detach()), self.sampler,
                            self.alpha1, self.alpha2)
        own = (margin > 0).to(V.dtype)
        ov = self.override.get(key)
        if ov is None:
            self.masks[key] = own
            self.log[key] = {"flips": 0, "max_flip_margin": 0.0, "pixels": own.numel(),
                             "min_abs_margin": float(margin.abs().min())}
            return own
        ov = ov.to(V.dtype).reshape(own.shape)
        diff = ov != own
        nflip = int(diff.sum())
        self.log[key] = {"flips": nflip, "pixels": own.numel(),
                         "max_flip_margin": float(margin[diff].abs().max()) if nflip else 0.0,
                         "min_abs_margin": float(margin.abs().min())}
        self.masks[key] = ov
        return ov


# --------------------------------------------------------------------------------------
# network
# --------------------------------------------------------------------------------------

def dense_block(params, prefix, x, widths):
    for t in range(len(widths)):
        x = torch.cat([x, lrelu(conv(params, "%s.%d" % (prefix, t), x))], 1)
    return x, conv(params, prefix + ".predict", x)


def context_block(params, prefix, x, widths, dilations):
    for t in range(len(widths)):
        x = lrelu(conv(params, "%s.%d" % (prefix, t), x, dilation=dilations[t]))
    return conv(params, prefix + ".predict", x)


def appflow_decoder(params, cfg, a, scale_idx, A_prev):
    # scale_idx 0 = scale 1 (appflow.reduce.0), 1 = scale 1/2 (appflow.reduce.1)
    g = lrelu(conv(params, "appflow.reduce.%d" % scale_idx, a))
    y5, res = dense_block(params, "appflow.estimator", torch.cat([g, A_prev], 1),
                          cfg["appflow_estimator"])
    A0 = A_prev + res
    return A0 + context_block(params, "appflow.context", torch.cat([y5, A0], 1),
                              cfg["appflow_context"], cfg["context_dilations"])


def appflow_net(params, cfg, x):
    """AppFlowNet-Lite (SPEC section 2.4), x: B x (Nc+3+1) x h x w -> B x 2 x h x w."""
    h, w = x.shape[-2:]
    a0 = lrelu(conv(params, "appflow.encoder.0", x))
    a0 = lrelu(conv(params, "appflow.encoder.1", a0))
    a1 = lrelu(conv(params, "appflow.encoder.2", a0, stride=2))
    a1 = lrelu(conv(params, "appflow.encoder.3", a1))
    zero = a1.new_zeros((a1.shape[0], 2) + tuple(a1.shape[-2:]))
    A_half = appflow_decoder(params, cfg, a1, 1, zero)
    A_prev = up_flow(A_half, 2, h, w)   # odd sizes: keep the first h rows, w columns
    return appflow_decoder(params, cfg, a0, 0, A_prev)


def refine_block(params, cfg, U, Fp, I, masks, key, sampler):
    """U = [U_f; U_b], Fp = [F'_1; F'_2], I = [I1^(s); I2^(s)] -> V, M, A (2N batches)."""
    M = masks.mask(key, U)
    A = M * appflow_net(params, cfg, torch.cat([Fp, I, M], 1))
    V = warp(U, A, sampler)
    return V, M, A


def image_pyramid(img, levels=NUM_LEVELS):
    pyr = [img]
    for _ in range(levels):
        pyr.append(F.avg_pool2d(pyr[-1], 2))
    return pyr


def forward(params, cfg, img1, img2, switches=None, masks=None, sampler=sample_bilinear,
            trace=None, corr_trace=None):
    """Both directions of the network (SPEC section 2) on a 2N batch.

    Returns a dict: flow (2N x 2 x H x W, [V_f; V_b]), `decoded` (each decoded level's
    flow, 1/64 first, in its own pixels) and `levels`, a list of dicts per
    refinement application (key, M, A, scale l) the inpainting loss needs.  `trace`, a list,
    receives (i, l, V) for each decoded level: its flow in that level's pixels (a probe's
    view, bench/level_probe.py); `corr_trace` receives (i, l, Vh, corr): the level's prior
    flow and its cost volume after the LReLU."""
    switches = make_switches(switches) if not isinstance(switches, dict) else switches
    masks = masks or MaskBook(sampler=sampler)
    N, _, H, W = img1.shape
    if H % 64 or W % 64:
        raise ValueError("input size %dx%d is not a multiple of 64 (pad first)" % (H, W))
    refine = switches["refine"]
    imgs = torch.cat([img1, img2], 0)
    ipyr = image_pyramid(imgs) if refine else None

    feats = []
    x = imgs
    for l in range(NUM_LEVELS):
        x = lrelu(conv(params, "pyramid.%d.0" % l, x, stride=2))
        x = lrelu(conv(params, "pyramid.%d.1" % l, x))
        feats.append(x)

    r = cfg["search_radius"]
    levels = []
    decoded = []
    V = None
    Fp = None
    for i in range(NUM_DECODED):
        l = NUM_LEVELS - i                 # pyramid level 6 .. 2
        Fa = feats[l - 1]                  # [F1; F2]
        Fb = swap_halves(Fa)               # [F2; F1]
        h, w = Fa.shape[-2:]
        if i == 0:
            Vh = Fa.new_zeros((2 * N, 2, h, w))
            Fw = Fb
        else:
            Vh = up_flow(V, 2, h, w)
            Fw = warp(Fb, Vh, sampler)
        Fa_n, Fw_n = corr_normalize(Fa, Fw, cfg.get("corr_normalize", "none"))
        corr = lrelu(correlation(Fa_n, Fw_n, r))
        if corr_trace is not None:
            corr_trace.append((i, l, Vh, corr))
        Fp = lrelu(conv(params, "reduce.%d" % i, Fa))
        x5, res = dense_block(params, "estimator", torch.cat([corr, Fp, Vh], 1),
                              cfg["estimator_widths"])
        U0 = Vh + res
        U = U0 + context_block(params, "context", torch.cat([x5, U0], 1),
                               cfg["context_widths"], cfg["context_dilations"])
        if refine:
            V, M, A = refine_block(params, cfg, U, Fp, ipyr[l], masks, i, sampler)
            levels.append({"key": i, "scale": l, "M": M, "A": A})
        else:
            V = U
        decoded.append(V)
        if trace is not None:
            trace.append((i, l, V))

    Vfull = up_flow(V, 4)
    if refine and cfg["final_refine"]:
        Fp_full = resize(Fp, H, W)         # bilinear, no value scaling
        Vfull, M, A = refine_block(params, cfg, Vfull, Fp_full, imgs, masks, "final", sampler)
        levels.append({"key": "final", "scale": 0, "M": M, "A": A})
    return {"flow": Vfull, "decoded": decoded, "levels": levels}


# --------------------------------------------------------------------------------------
# losses
# --------------------------------------------------------------------------------------

def psi(x):
    return (x.abs() + 0.01) ** 0.4


def crop_raw(raw, p0, h, w):
    """I(p) = I^r(p0 + p) for integer p0 (N x 2, x then y)."""
    out = []
    for n in range(raw.shape[0]):
        x0 = int(round(float(p0[n, 0])))
        y0 = int(round(float(p0[n, 1])))
        if abs(float(p0[n, 0]) - x0) > 0 or abs(float(p0[n, 1]) - y0) > 0:
            raise ValueError("non-integer crop offset p0")
        if x0 < 0 or y0 < 0 or x0 + w > raw.shape[-1] or y0 + h > raw.shape[-2]:
            raise ValueError("crop at p0=(%d,%d) of %dx%d leaves the raw frame %dx%d"
                             % (x0, y0, w, h, raw.shape[-1], raw.shape[-2]))
        out.append(raw[n:n + 1, :, y0:y0 + h, x0:x0 + w])
    return torch.cat(out, 0)


def norm_sum(m, e):
    """sum(m_f e_f)/(sum m_f + 1e-6) + sum(m_b e_b)/(sum m_b + 1e-6) over the 2N batch."""
    n = m.shape[0] // 2
    tf = (m[:n] * e[:n]).sum() / (m[:n].sum() + 1e-6)
    tb = (m[n:] * e[n:]).sum() / (m[n:].sum() + 1e-6)
    return tf + tb


_CENSUS_KERNELS = {}


def _census_kernel(radius, dtype):
    key = (radius, dtype)
    if key not in _CENSUS_KERNELS:
        k = 2 * radius + 1
        K = torch.zeros((k * k, 1, k, k), dtype=dtype)
        for o in range(k * k):
            K[o, 0, o // k, o % k] += 1.0
            K[o, 0, radius, radius] -= 1.0
        _CENSUS_KERNELS[key] = K
    return _CENSUS_KERNELS[key]


def census_t(img, radius=3):
    """t_o for the 49 offsets o = (dy, dx) of a 7x7 window (index (dy+3)*7 + dx+3),
    B x 49 x H x W; d_o = grey(p + o) - grey(p) with zero padding outside, as one conv."""
    grey = (0.2989 * img[:, 0:1] + 0.5870 * img[:, 1:2] + 0.1140 * img[:, 2:3]) * 255.0
    d = F.conv2d(grey, _census_kernel(radius, grey.dtype), padding=radius)
    return d / torch.sqrt(0.81 + d * d)


def census_error(a, b):
    diff = census_t(a) - census_t(b)
    sq = diff * diff
    return psi((sq / (0.1 + sq)).sum(1, keepdim=True))


def border_mask(h, w, b, dtype):
    m = torch.zeros((1, 1, h, w), dtype=dtype)
    m[:, :, b:h - b, b:w - b] = 1
    return m


def in_closed(qx, qy, w, h):
    return ((qx >= 0) & (qx <= w - 1) & (qy >= 0) & (qy <= h - 1))


def losses(out, raw1, raw2, p0, switches=None, lambdas=None, masks=None,
           sampler=sample_bilinear):
    """SPEC sections 3-5.  Returns dict photo, census, inpaint, smooth, total (0-dim) and
    the output masks occ (2N x 1 x H x W, [M_f; M_b]).  lambdas["smooth_edge"] = a > 0
    (not SPEC) weights each difference of L_s by exp(-a * mean_c |dI|), the same
    difference of the frame the flow starts in (I1 for V_f, I2 for V_b);
    lambdas["multiscale"] > 0 (not SPEC) adds that weight times the photometric and census
    terms of each decoded level coarser than 1/4, upsampled (occflow's docs/LOSSES.md)."""
    switches = make_switches(switches) if not isinstance(switches, dict) else switches
    lambdas = make_lambdas(lambdas) if not isinstance(lambdas, dict) else lambdas
    masks = masks or MaskBook(sampler=sampler)
    V = out["flow"]
    N2, _, H, W = V.shape
    N = N2 // 2
    dt = V.dtype
    c1 = crop_raw(raw1, p0, H, W)
    c2 = crop_raw(raw2, p0, H, W)
    Ia = torch.cat([c1, c2], 0)           # I1 for the forward half, I2 for the backward
    xs, ys = pixel_grid(H, W, dt)

    M = masks.mask("out", V)
    with torch.no_grad():
        inframe = in_closed(xs + V[:, 0], ys + V[:, 1], W, H).unsqueeze(1).to(dt)
    M_omega = M * inframe

    def warped(V):
        """I2~ (and I1~) for the flows V, and the validity of each sample (SPEC section 4)."""
        if switches["bdw"]:
            rawb = torch.cat([raw2, raw1], 0)
            p0b = torch.cat([p0, p0], 0).to(dt)
            qx = p0b[:, 0].view(N2, 1, 1) + xs + V[:, 0]
            qy = p0b[:, 1].view(N2, 1, 1) + ys + V[:, 1]
            with torch.no_grad():
                valid = in_closed(qx, qy, rawb.shape[-1], rawb.shape[-2]).unsqueeze(1).to(dt)
            return sampler(rawb, qx, qy), valid
        return warp(swap_halves(Ia), V, sampler), torch.ones_like(M)

    Iw, valid = warped(V)

    m = (1 - M_omega) * valid if switches["exclude_occlusion"] else valid
    photo = norm_sum(m, psi(Ia - Iw).mean(1, keepdim=True))
    census = norm_sum(m * border_mask(H, W, 3, dt), census_error(Ia, Iw))

    inpaint = V.new_zeros(())
    if switches["inpainting"] and switches["refine"]:
        ipyr = image_pyramid(Ia)
        for lv in out["levels"]:
            I = ipyr[lv["scale"]]
            Ml = lv["M"]
            Qw = warp(I * (1 - Ml), lv["A"], sampler)
            inpaint = inpaint + norm_sum(Ml, psi(I - Qw).mean(1, keepdim=True))

    smooth = V.new_zeros(())
    edge = lambdas.get("smooth_edge", 0.0)
    for half, I in ((V[:N], c1), (V[N:], c2)):
        dx = (half[:, :, :, 1:] - half[:, :, :, :-1]).abs()
        dy = (half[:, :, 1:, :] - half[:, :, :-1, :]).abs()
        if edge > 0:
            dx = dx * torch.exp(-edge * (I[:, :, :, 1:] - I[:, :, :, :-1]).abs().mean(1, keepdim=True))
            dy = dy * torch.exp(-edge * (I[:, :, 1:, :] - I[:, :, :-1, :]).abs().mean(1, keepdim=True))
        smooth = smooth + dx.mean() + dy.mean()

    total = (lambdas["photo"] * photo + lambdas["census"] * census
             + lambdas["inpaint"] * inpaint + lambdas["smooth"] * smooth)
    multiscale = V.new_zeros(())
    if lambdas.get("multiscale", 0.0) > 0:
        # Each decoded level coarser than 1/4, upsampled to full resolution, through the
        # photometric and census terms weighted by BDW's validity alone.
        for Vl in out["decoded"][:-1]:
            Iw_l, valid_l = warped(up_flow(Vl, H // Vl.shape[-2]))
            multiscale = multiscale + lambdas["photo"] * norm_sum(
                valid_l, psi(Ia - Iw_l).mean(1, keepdim=True)) + lambdas["census"] * norm_sum(
                valid_l * border_mask(H, W, 3, dt), census_error(Ia, Iw_l))
        total = total + lambdas["multiscale"] * multiscale
    coarse = V.new_zeros(())
    if lambdas.get("coarse_level", 0.0) > 0:
        # Each decoded level coarser than 1/4 at its own resolution: the frames average-pooled
        # to it, warped by the level's flow (its own pixels, no raw window), the photometric
        # and census terms weighted by the sample's validity. A 36 px error is 2 px at 1/16.
        ipyr = image_pyramid(Ia)
        for Vl in out["decoded"][:-1]:
            h, w = Vl.shape[-2:]
            I = ipyr[int(round(math.log2(H / h)))]
            lx, ly = pixel_grid(h, w, dt)
            with torch.no_grad():
                valid_l = in_closed(lx + Vl[:, 0], ly + Vl[:, 1], w, h).unsqueeze(1).to(dt)
            Iw_l = warp(swap_halves(I), Vl, sampler)
            coarse = coarse + lambdas["photo"] * norm_sum(valid_l, psi(I - Iw_l).mean(1, keepdim=True))
            if h > 6 and w > 6:
                coarse = coarse + lambdas["census"] * norm_sum(
                    valid_l * border_mask(h, w, 3, dt), census_error(I, Iw_l))
        total = total + lambdas["coarse_level"] * coarse
    return {"photo": photo, "census": census, "inpaint": inpaint, "smooth": smooth,
            "multiscale": multiscale, "coarse_level": coarse, "total": total, "occ": M}


def step_forward(params, cfg, img1, img2, raw1, raw2, p0, switches=None, lambdas=None,
                 alpha1=ALPHA1, alpha2=ALPHA2, mask_override=None, sampler="spec"):
    """Forward + losses of one training step; call .backward() on result['loss']['total']."""
    smp = SAMPLERS[sampler] if isinstance(sampler, str) else sampler
    switches = make_switches(switches)
    masks = MaskBook(alpha1, alpha2, mask_override, smp)
    out = forward(params, cfg, img1, img2, switches, masks, smp)
    loss = losses(out, raw1, raw2, p0, switches, lambdas, masks, smp)
    return {"out": out, "loss": loss, "masks": masks}


def make_optimizer(params, lr=1e-4, weight_decay=0.0):
    """Adam of SPEC section 6 (AdamW with decoupled decay; decay 0 is plain Adam)."""
    return torch.optim.AdamW(list(params.values()), lr=lr, betas=(0.9, 0.999), eps=1e-8,
                             weight_decay=weight_decay)


# --------------------------------------------------------------------------------------
# safetensors (by hand: no safetensors package on Debian 12)
# --------------------------------------------------------------------------------------

_ST_DTYPES = {"F64": np.float64, "F32": np.float32, "F16": np.float16, "I64": np.int64,
              "I32": np.int32, "I16": np.int16, "I8": np.int8, "U8": np.uint8,
              "BOOL": np.bool_}
_NP_TO_ST = {np.dtype(v): k for k, v in _ST_DTYPES.items()}


def read_safetensors(path):
    """-> (dict name -> numpy array, metadata dict str -> str)."""
    with open(path, "rb") as f:
        data = f.read()
    if len(data) < 8:
        raise ValueError("%s: too short for safetensors" % path)
    (n,) = struct.unpack("<Q", data[:8])
    if 8 + n > len(data):
        raise ValueError("%s: header length %d beyond the file" % (path, n))
    header = json.loads(data[8:8 + n].decode("utf-8"))
    meta = header.pop("__metadata__", {}) or {}
    base = 8 + n
    tensors = {}
    for name, info in header.items():
        dt = info["dtype"]
        if dt not in _ST_DTYPES:
            raise ValueError("%s: tensor %s has unsupported dtype %s" % (path, name, dt))
        a, b = info["data_offsets"]
        arr = np.frombuffer(data[base + a:base + b], dtype=np.dtype(_ST_DTYPES[dt]).newbyteorder("<"))
        tensors[name] = arr.reshape(info["shape"]).astype(_ST_DTYPES[dt])
    return tensors, meta


def write_safetensors(path, tensors, metadata=None):
    """tensors: dict name -> numpy array or torch tensor (written in its dtype, LE)."""
    header = {}
    blobs = []
    off = 0
    for name in tensors:
        t = tensors[name]
        if isinstance(t, torch.Tensor):
            t = t.detach().cpu().numpy()
        t = np.ascontiguousarray(t)
        dt = _NP_TO_ST[t.dtype]
        raw = t.astype(t.dtype.newbyteorder("<")).tobytes()
        header[name] = {"dtype": dt, "shape": list(t.shape), "data_offsets": [off, off + len(raw)]}
        blobs.append(raw)
        off += len(raw)
    if metadata:
        header["__metadata__"] = {str(k): str(v) for k, v in metadata.items()}
    h = json.dumps(header, separators=(",", ":")).encode("utf-8")
    h += b" " * ((8 - len(h) % 8) % 8)
    with open(path, "wb") as f:
        f.write(struct.pack("<Q", len(h)))
        f.write(h)
        for b in blobs:
            f.write(b)


def save_checkpoint(path, params, cfg, preset="", step=0, stage=0, rng=""):
    tensors = {k: v.detach().to(torch.float32) for k, v in params.items()}
    write_safetensors(path, tensors, {"config": json.dumps(cfg), "preset": preset,
                                      "step": str(step), "stage": str(stage), "rng": rng})


def load_checkpoint(path, cfg=None, dtype=torch.float32, requires_grad=True):
    """-> (params, cfg, metadata).  Checks every expected parameter is present with its shape."""
    tensors, meta = read_safetensors(path)
    if cfg is None:
        cfg = stored_config(meta)
        if cfg is None:
            raise ValueError("%s: no config or preset in the metadata" % path)
    params = {}
    for name, shape in param_shapes(cfg).items():
        if name not in tensors:
            raise ValueError("%s: parameter %s missing" % (path, name))
        if tuple(tensors[name].shape) != tuple(shape):
            raise ValueError("%s: %s has shape %s, config wants %s"
                             % (path, name, tensors[name].shape, shape))
        params[name] = torch.from_numpy(tensors[name].astype(np.float64)).to(dtype) \
            .requires_grad_(requires_grad)
    return params, cfg, meta


# --------------------------------------------------------------------------------------
# step dumps (SPEC section 8)
# --------------------------------------------------------------------------------------

DUMP_FORMAT = "occflow-step-dump/1"
LOSS_TERMS = ("photo", "census", "inpaint", "smooth", "total")


def level_mask_name(direction, key):
    """Dump name of a refinement mask: out.occ_f.0 .. out.occ_f.4, out.occ_f.final."""
    return "out.occ_%s.%s" % (direction, key)


def masks_from_dump(tensors, with_levels=True):
    """mask_override dict from a dump's out.occ_* tensors (N x 1 x h x w each)."""
    ov = {}

    def pair(nf, nb):
        if nf in tensors and nb in tensors:
            return torch.from_numpy(np.concatenate([tensors[nf], tensors[nb]], 0).astype(np.float64))
        return None

    out = pair("out.occ_f", "out.occ_b")
    if out is not None:
        ov["out"] = out
    if with_levels:
        for key in list(range(NUM_DECODED)) + ["final"]:
            m = pair(level_mask_name("f", key), level_mask_name("b", key))
            if m is not None:
                ov[key] = m
    return ov


def run_step(params, cfg, img1, img2, raw1, raw2, p0, switches=None, lambdas=None,
             alpha1=ALPHA1, alpha2=ALPHA2, mask_override=None, sampler="spec"):
    """One forward + backward (no optimizer step).  Returns (named tensors in the dump's
    naming, MaskBook).  Gradients of parameters the step does not reach are zeros."""
    for p in params.values():
        p.grad = None
    r = step_forward(params, cfg, img1, img2, raw1, raw2, p0, switches, lambdas,
                     alpha1, alpha2, mask_override, sampler)
    r["loss"]["total"].backward()
    V = r["out"]["flow"].detach()
    N = V.shape[0] // 2
    occ = r["loss"]["occ"]
    res = {"out.flow_f": V[:N], "out.flow_b": V[N:], "out.occ_f": occ[:N], "out.occ_b": occ[N:]}
    for lv in r["out"]["levels"]:
        res[level_mask_name("f", lv["key"])] = lv["M"][:N]
        res[level_mask_name("b", lv["key"])] = lv["M"][N:]
    for t in LOSS_TERMS:
        res["loss." + t] = r["loss"][t].detach().reshape(1)
    for name, p in params.items():
        res["grad." + name] = p.grad.detach() if p.grad is not None else torch.zeros_like(p)
    return res, r["masks"]


def dump_metadata(cfg, preset, switches, lambdas, alpha1, alpha2, producer):
    return {"format": DUMP_FORMAT, "producer": producer, "preset": preset,
            "config": json.dumps(cfg), "switches": json.dumps(switches),
            "lambdas": json.dumps(lambdas), "alpha1": repr(float(alpha1)),
            "alpha2": repr(float(alpha2))}
