#include "reference/model_ref.h"

#include <stdexcept>

#include "reference/conv2d_ref.h"
#include "reference/correlation_ref.h"
#include "reference/moments_norm_ref.h"
#include "reference/pool_ref.h"
#include "reference/resize_ref.h"
#include "reference/warp_ref.h"

namespace occ::ref {
namespace {

const RefTensor& param(const ParamMap& p, const std::string& name) {
  auto it = p.find(name);
  if (it == p.end()) throw std::invalid_argument("model_ref: no parameter " + name);
  return it->second;
}

bool has_conv(const ParamMap& p, const std::string& name) {
  return p.count(name + ".weight") > 0;
}

// conv(k, cout, d, s) of SPEC §1 with the weights of `name` (k from the weight's shape).
RefTensor conv(const ParamMap& p, const std::string& name, const RefTensor& x, int stride,
               int dilation, bool lrelu) {
  const RefTensor& w = param(p, name + ".weight");
  const RefTensor& b = param(p, name + ".bias");
  if (w.s.c != x.s.c || w.s.h != w.s.w || w.s.h % 2 == 0 || b.s.numel() != w.s.n)
    throw std::invalid_argument("model_ref: " + name + " weight " + w.s.str() + " bias " +
                                b.s.str() + " on input " + x.s.str());
  ConvSpec spec;
  spec.k = w.s.h;
  spec.stride = stride;
  spec.dilation = dilation;
  spec.lrelu = lrelu;
  return conv2d_forward(x, w, b, spec);
}

RefTensor add(const RefTensor& a, const RefTensor& b) {
  if (a.s.numel() != b.s.numel()) throw std::invalid_argument("model_ref: add shapes");
  RefTensor y = a;
  for (size_t i = 0; i < y.d.size(); ++i) y.d[i] += b.d[i];
  return y;
}

// a * m, m one channel broadcast over a's channels.
RefTensor mask_multiply(const RefTensor& a, const RefTensor& m) {
  RefTensor y = a;
  for (int n = 0; n < a.s.n; ++n)
    for (int c = 0; c < a.s.c; ++c)
      for (int yy = 0; yy < a.s.h; ++yy)
        for (int x = 0; x < a.s.w; ++x) y.at(n, c, yy, x) *= m.at(n, 0, yy, x);
  return y;
}

// [b_N..2N; b_0..N]: the partner frame of every sample of the 2N batch.
RefTensor swap_halves(const RefTensor& a) {
  RefTensor y(a.s);
  const size_t half = a.d.size() / 2;
  std::copy(a.d.begin() + half, a.d.end(), y.d.begin());
  std::copy(a.d.begin(), a.d.begin() + half, y.d.begin() + half);
  return y;
}

// up-f of a flow or feature map to out_h x out_w (factor f, the first rows / columns of
// the f-times map when the target is smaller, SPEC §2.4).
RefTensor up(const RefTensor& x, int f, int out_h, int out_w, bool flow) {
  return resize(x, Shape{x.s.n, x.s.c, out_h, out_w}, f, f, flow);
}

int count_convs(const ParamMap& p, const std::string& prefix) {
  int t = 0;
  while (has_conv(p, prefix + std::to_string(t))) ++t;
  return t;
}

// SPEC §2.2 steps 5-6 (and §2.4's decoder): dense block on x0, residual on the previous
// flow, dilated context on cat(x5, U0); returns prev + r + r'.
RefTensor dense_and_context(const ParamMap& p, const std::string& prefix, const RefTensor& x0,
                            const RefTensor& prev, const ModelRefOptions& opt) {
  RefTensor x = x0;
  const int ne = count_convs(p, prefix + "estimator.");
  for (int t = 0; t < ne; ++t) {
    RefTensor y = conv(p, prefix + "estimator." + std::to_string(t), x, 1, 1, true);
    x = concat_channels({&x, &y});
  }
  RefTensor u0 = add(prev, conv(p, prefix + "estimator.predict", x, 1, 1, false));
  RefTensor y = concat_channels({&x, &u0});
  const int nctx = count_convs(p, prefix + "context.");
  if (nctx != int(opt.context_dilations.size()))
    throw std::invalid_argument("model_ref: " + std::to_string(nctx) + " " + prefix +
                                "context convs, dilations for " +
                                std::to_string(opt.context_dilations.size()));
  for (int t = 0; t < nctx; ++t)
    y = conv(p, prefix + "context." + std::to_string(t), y, 1, opt.context_dilations[size_t(t)],
             true);
  return add(u0, conv(p, prefix + "context.predict", y, 1, 1, false));
}

// The refinement block (SPEC §2.3) on the 2N-batched U with F' and the image pyramid
// level of this scale.
void refine(const ParamMap& p, ModelRefLevel& lv, const RefTensor& image,
            const ModelRefOptions& opt) {
  lv.occ = occlusion_masks(lv.U, opt.alpha1, opt.alpha2);
  const size_t k = size_t(lv.level);
  const bool held = k < opt.fixed_masks.size() && opt.fixed_masks[k].s.numel() > 0;
  lv.M = held ? opt.fixed_masks[k] : lv.occ.occ;
  if (lv.M.s.n != lv.U.s.n || lv.M.s.c != 1 || lv.M.s.h != lv.U.s.h || lv.M.s.w != lv.U.s.w)
    throw std::invalid_argument("model_ref: held mask " + lv.M.s.str() + " for U " + lv.U.s.str());
  RefTensor in = concat_channels({&lv.fprime, &image, &lv.M});
  lv.A = mask_multiply(appflow_forward(p, in, opt), lv.M);
  lv.V = warp_forward(lv.U, lv.A);
}

}  // namespace

RefTensor concat_channels(const std::vector<const RefTensor*>& parts) {
  const Shape s0 = parts.at(0)->s;
  int c = 0;
  for (const RefTensor* t : parts) {
    if (t->s.n != s0.n || t->s.h != s0.h || t->s.w != s0.w)
      throw std::invalid_argument("model_ref: concat " + t->s.str() + " with " + s0.str());
    c += t->s.c;
  }
  RefTensor y(Shape{s0.n, c, s0.h, s0.w});
  const size_t plane = size_t(s0.h) * s0.w;
  for (int n = 0; n < s0.n; ++n) {
    int c0 = 0;
    for (const RefTensor* t : parts) {
      std::copy(t->d.begin() + ptrdiff_t(size_t(n) * t->s.c * plane),
                t->d.begin() + ptrdiff_t(size_t(n + 1) * t->s.c * plane),
                y.d.begin() + ptrdiff_t((size_t(n) * c + c0) * plane));
      c0 += t->s.c;
    }
  }
  return y;
}

RefTensor appflow_forward(const ParamMap& p, const RefTensor& x, const ModelRefOptions& opt) {
  RefTensor a0 =
      conv(p, "appflow.encoder.1", conv(p, "appflow.encoder.0", x, 1, 1, true), 1, 1, true);
  RefTensor a1 =
      conv(p, "appflow.encoder.3", conv(p, "appflow.encoder.2", a0, 2, 1, true), 1, 1, true);
  auto decoder = [&](const RefTensor& a, const std::string& reduce, const RefTensor& prev) {
    RefTensor g = conv(p, reduce, a, 1, 1, true);
    RefTensor y0 = concat_channels({&g, &prev});
    return dense_and_context(p, "appflow.", y0, prev, opt);
  };
  // Scale 1/2 (ceil(h/2) x ceil(w/2)) with a zero previous flow, then scale 1 from up2 of
  // it, keeping the first h rows and w columns.
  RefTensor half = decoder(a1, "appflow.reduce.1", RefTensor(Shape{x.s.n, 2, a1.s.h, a1.s.w}));
  return decoder(a0, "appflow.reduce.0", up(half, 2, x.s.h, x.s.w, true));
}

ModelRefOutputs model_forward(const ParamMap& p, const RefTensor& images,
                              const ModelRefOptions& opt) {
  const Shape in = images.s;
  if (in.c != 3 || in.n % 2 || in.h % 64 || in.w % 64)
    throw std::invalid_argument("model_ref: images " + in.str());
  ModelRefOutputs out;

  // 2.1: feature pyramid of both frames (the batch [I1; I2] holds F1 then F2).
  std::vector<RefTensor> feats;  // level l = 1..6 at l - 1
  RefTensor x = images;
  for (int l = 0; l < 6; ++l) {
    const std::string n = "pyramid." + std::to_string(l);
    x = conv(p, n + ".1", conv(p, n + ".0", x, 2, 1, true), 1, 1, true);
    feats.push_back(x);
  }
  // Image pyramid I^(s): 2x2 average pooling s times (SPEC §1).
  std::vector<RefTensor> imgs{images};
  for (int s = 1; s <= 6; ++s) imgs.push_back(avgpool2x2(imgs.back()));

  // 2.2: decoding loop. Sample n of the batch pairs F_a = feats[n] with F_b = its partner.
  RefTensor V;
  for (int i = 0; i < 5; ++i) {
    const int l = 6 - i, h = in.h >> l, w = in.w >> l;
    const RefTensor& Fa = feats[size_t(l - 1)];
    const RefTensor Fb = swap_halves(Fa);
    RefTensor Vh = i == 0 ? RefTensor(Shape{in.n, 2, h, w}) : up(V, 2, h, w, true);
    const RefTensor Fw = i == 0 ? Fb : warp_forward(Fb, Vh);
    RefTensor Phi;
    if (opt.corr_normalize) {
      MomentsNormOut nrm = moments_norm_forward(Fa, Fw);
      Phi = correlation_forward(nrm.ya, nrm.yb, opt.search_radius, true);
    } else {
      Phi = correlation_forward(Fa, Fw, opt.search_radius, true);
    }
    ModelRefLevel lv;
    lv.level = i;
    lv.fprime = conv(p, "reduce." + std::to_string(i), Fa, 1, 1, true);
    RefTensor x0 = concat_channels({&Phi, &lv.fprime, &Vh});
    lv.U = dense_and_context(p, "", x0, Vh, opt);
    if (opt.refine)
      refine(p, lv, imgs[size_t(l)], opt);
    else
      lv.V = lv.U;
    V = lv.V;
    out.levels.push_back(std::move(lv));
  }
  RefTensor full = up(V, 4, in.h, in.w, true);
  if (opt.refine && opt.final_refine) {
    ModelRefLevel lv;
    lv.level = 5;
    lv.U = full;
    lv.fprime = up(out.levels.back().fprime, 4, in.h, in.w, false);
    refine(p, lv, images, opt);
    out.flow = lv.V;
    out.levels.push_back(std::move(lv));
  } else {
    out.flow = full;
  }
  return out;
}

}  // namespace occ::ref
