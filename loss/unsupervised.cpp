#include "loss/unsupervised.h"

#include <fmt/format.h>

#include "engine/nn/nn.h"
#include "loss/bdw.h"
#include "loss/census.h"
#include "loss/inpainting.h"
#include "loss/photometric.h"
#include "loss/smoothness.h"
#include "net/occlusion.h"

namespace occ::loss {

LossTerms unsupervised_loss(Graph& g, const net::ModelOutputs& out, const LossInputs& in,
                            const Switches& sw, const Lambdas& lambdas, float alpha1, float alpha2,
                            float batch_share) {
  const Shape fs = g.shape(out.flow);
  const int N = fs.n / 2;
  if (!(g.shape(in.first) == Shape{fs.n, 3, fs.h, fs.w}))
    throw std::invalid_argument(
        fmt::format("loss: images {} do not match the flow {}", g.shape(in.first).str(), fs.str()));
  g.segment("losses");
  LossTerms t;
  net::OcclusionMasks m = net::occlusion_masks(g, out.flow, alpha1, alpha2);
  t.occ = m.occ;
  t.occ_in_frame = m.occ_in_frame;
  // I2~ for a flow: BDW from the raw frames (with its validity), or the plain warp.
  auto warp_second = [&](Value flow) {
    return sw.bdw ? bdw(g, in.raw_second, flow, in.p0)
                  : BdwResult{nn::warp(g, in.second, flow), Value{}};
  };
  const BdwResult wr = warp_second(out.flow);
  t.warped = wr.warped;
  const Value valid = t.valid = wr.valid;
  if (sw.bdw) t.in_frame = nn::mean(g, g.stop_gradient(wr.valid));
  // Weights: (1 - M_Omega) * valid with exclusion on, valid alone with it off.
  Value photo_norm, census_norm;
  if (sw.exclude_occlusion) {
    t.photo = photometric(g, in.first, t.warped, m.occ_in_frame, valid, N, true, &photo_norm);
    t.census = census(g, in.first, t.warped, m.occ_in_frame, valid, N, true, &census_norm);
  } else {
    t.photo = photometric(g, in.first, t.warped, valid, Value{}, N, false, &photo_norm);
    t.census = census(g, in.first, t.warped, valid, Value{}, N, false, &census_norm);
  }
  t.norms = {photo_norm, census_norm};
  t.smooth = smoothness(g, out.flow, N, in.first, lambdas.smooth_edge);
  Value total = nn::axpby(g, t.photo, lambdas.photo, t.census, lambdas.census, "loss.pc");
  total = nn::axpby(g, total, 1.0f, t.smooth, lambdas.smooth * batch_share, "loss.pcs");
  if (sw.inpainting) {
    // Every level that ran the refinement block, on the un-jittered image pyramid.
    std::vector<Value> pyramid{in.first};
    Value la;
    for (const auto& lv : out.levels) {
      if (!lv.A.valid()) continue;
      int s = 0;
      while ((fs.h >> s) > lv.h) ++s;
      while (int(pyramid.size()) <= s) pyramid.push_back(nn::avgpool2x2(g, pyramid.back()));
      Value img = pyramid[s];
      Value q = inpainting_source(g, img, lv.M);
      Value qw = nn::warp(g, q, lv.A);
      Value level_norm;
      Value term = masked_psi(g, img, qw, lv.M, N, &level_norm);
      t.norms.push_back(level_norm);
      la = la.valid() ? nn::add(g, la, term) : term;
    }
    if (!la.valid())
      throw std::invalid_argument(
          "loss: the inpainting loss needs the refinement block (refine on)");
    t.inpaint = la;
    total = nn::axpby(g, total, 1.0f, la, lambdas.inpaint, "loss.total");
  }
  t.multiscale_norms_from = t.norms.size();
  if (lambdas.multiscale > 0) {
    // Every decoded level coarser than 1/4 (whose flow out.flow already is), upsampled.
    Value ms;
    for (const auto& lv : out.levels) {
      if (lv.level >= 4) continue;
      const int f = fs.h / lv.h;
      const BdwResult r = warp_second(nn::upsample(g, lv.V, f, fs.h, fs.w, true));
      Value pn, cn;
      Value p = photometric(g, in.first, r.warped, r.valid, Value{}, N, false, &pn);
      Value c = census(g, in.first, r.warped, r.valid, Value{}, N, false, &cn);
      t.norms.push_back(pn);
      t.norms.push_back(cn);
      Value term = nn::axpby(g, p, lambdas.photo, c, lambdas.census, "loss.multiscale.level");
      ms = ms.valid() ? nn::add(g, ms, term) : term;
    }
    if (!ms.valid())
      throw std::invalid_argument("loss: lambdas.multiscale needs decoded levels coarser than 1/4");
    t.multiscale = ms;
    total = nn::axpby(g, total, 1.0f, ms, lambdas.multiscale, "loss.total.multiscale");
  }
  t.total = total;
  return t;
}

}  // namespace occ::loss
