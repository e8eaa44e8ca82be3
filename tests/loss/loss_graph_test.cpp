// The loss/ graph functions: wiring of the fused loss ops into a Graph (inputs, stop-gradient
// masks, saved normalisers, gradient accumulation across terms), against the double
// references of reference/loss_ref.h. The kernels themselves are covered by the
// conformance suites loss_psi, loss_census, loss_smoothness, loss_occlusion.
#include <gtest/gtest.h>

#include <cmath>

#include "engine/graph/graph.h"
#include "engine/nn/nn.h"
#include "loss/census.h"
#include "loss/inpainting.h"
#include "loss/photometric.h"
#include "loss/smoothness.h"
#include "net/occlusion.h"
#include "reference/loss_ref.h"
#include "tests/common/test_context.h"

namespace occ {
namespace {

std::vector<float> f32(const ref::RefTensor& t) {
  return t.to_float();
}

double max_rel(const std::vector<float>& got, const ref::RefTensor& want) {
  return ref::rel_error(got, want.d);
}

ref::RefTensor binary_mask(ref::Rng& rng, Shape s) {
  ref::RefTensor m = rng.tensor({s.n, 1, s.h, s.w}, 0, 1);
  for (auto& v : m.d) v = v < 0.3 ? 0.0 : 1.0;
  return m;
}

TEST(LossGraph, TotalOfPhotometricCensusSmoothness) {
  // L = L_p + 0.01 L_c + 0.05 L_s; first and warped both get gradients from two terms
  // (photometric overwrites, census accumulates), flow from smoothness.
  ref::Rng rng(7);
  const int half = 2;
  Shape is{2 * half, 3, 12, 10}, fs{2 * half, 2, 12, 10};
  ref::RefTensor first = rng.tensor(is, 0, 1), warped = rng.tensor(is, 0, 1);
  ref::RefTensor flow = rng.tensor(fs, -2, 2);
  ref::RefTensor mo = binary_mask(rng, is), valid = binary_mask(rng, is);

  Graph g(testing::context());
  Value vfirst = g.parameter("first", is), vwarped = g.parameter("warped", is);
  Value vflow = g.parameter("flow", fs);
  Value vmo = g.input("m_omega", {is.n, 1, is.h, is.w}),
        vvalid = g.input("valid", {is.n, 1, is.h, is.w});
  Value lp = loss::photometric(g, vfirst, vwarped, vmo, vvalid, half, true);
  Value lc = loss::census(g, vfirst, vwarped, vmo, vvalid, half, true);
  Value ls = loss::smoothness(g, vflow, half);
  Value total = nn::axpby(g, nn::axpby(g, lp, 1.0f, lc, 0.01f), 1.0f, ls, 0.05f);
  g.keep(lp, "lp");
  g.keep(lc, "lc");
  g.keep(ls, "ls");
  g.keep(total, "total");
  g.backward(total);
  g.compile();
  g.upload("first", f32(first));
  g.upload("warped", f32(warped));
  g.upload("flow", f32(flow));
  g.upload("m_omega", f32(mo));
  g.upload("valid", f32(valid));

  ref::WeightsRef w{&mo, &valid, true};
  ref::RefTensor pa, pb, ca, cb, sg;
  double rp = ref::psi_loss(first, warped, w, half, 1.0, &pa, &pb);
  // (the references return the unscaled loss; gout scales their gradients)
  double rc = ref::census_loss(first, warped, w, half, 0.01, &ca, &cb);
  double rs = ref::smoothness_loss(flow, half, 0.05, &sg);
  double rt = rp + 0.01 * rc + 0.05 * rs;
  for (int rep = 0; rep < 2; ++rep) {  // replay: gradients overwrite, never pile up
    g.run();
    EXPECT_NEAR(g.read("lp")[0], rp, 1e-4 * rp);
    EXPECT_NEAR(g.read("lc")[0], rc, 1e-4 * rc);
    EXPECT_NEAR(g.read("ls")[0], rs, 1e-4 * rs);
    EXPECT_NEAR(g.read("total")[0], rt, 1e-4 * rt);
    ref::RefTensor ga = pa, gb = pb;
    for (size_t i = 0; i < ga.d.size(); ++i) {
      ga.d[i] += ca.d[i];
      gb.d[i] += cb.d[i];
    }
    EXPECT_LT(max_rel(g.read_grad(vfirst), ga), 1e-4);
    EXPECT_LT(max_rel(g.read_grad(vwarped), gb), 1e-4);
    EXPECT_LT(max_rel(g.read_grad(vflow), sg), 1e-4);
  }
}

TEST(LossGraph, OcclusionMasksFeedThePhotometricWeight) {
  // M_Omega computed in the graph from a flow input weights the photometric term; the masks
  // take no gradient (the flow is an input here, the warped image a parameter).
  ref::Rng rng(11);
  const int half = 1;
  Shape fs{2, 2, 16, 13}, is{2, 3, 16, 13};
  ref::RefTensor flow = rng.tensor(fs, -1.5, 1.5);
  for (int y = 0; y < fs.h; ++y)  // roughly consistent pair: a mix of occluded and visible
    for (int x = 0; x < fs.w; ++x)
      for (int c = 0; c < 2; ++c)
        flow.at(1, c, y, x) = double(float(-flow.at(0, c, y, x) + rng.uniform(-0.7, 0.7)));
  ref::RefTensor first = rng.tensor(is, 0, 1), warped = rng.tensor(is, 0, 1);
  ref::OcclusionRef want = ref::occlusion_masks(flow, 0.05, 0.5);

  Graph g(testing::context());
  Value vflow = g.input("flow", fs), vfirst = g.input("first", is);
  Value vwarped = g.parameter("warped", is);
  net::OcclusionMasks m = net::occlusion_masks(g, vflow);
  g.keep(m.occ, "occ");
  g.keep(m.occ_in_frame, "occ_in_frame");
  Value lp = loss::photometric(g, vfirst, vwarped, m.occ_in_frame, Value{}, half, true);
  g.keep(lp, "lp");
  g.backward(lp);
  g.compile();
  g.upload("flow", f32(flow));
  g.upload("first", f32(first));
  g.upload("warped", f32(warped));
  g.run();
  std::vector<float> occ = g.read("occ"), mo = g.read("occ_in_frame");
  int ties = 0, occluded = 0;
  for (size_t i = 0; i < occ.size(); ++i) {
    bool tie = std::abs(want.lhs.d[i] - want.rhs.d[i]) <= 1e-4 * (1 + want.rhs.d[i]);
    ties += tie;
    occluded += want.occ.d[i] > 0;
    if (!tie) {
      EXPECT_EQ(occ[i], float(want.occ.d[i])) << i;
    }
  }
  ASSERT_EQ(ties, 0) << "regenerate: a near-tie makes the weighted reference ambiguous";
  EXPECT_GT(occluded, 0);
  EXPECT_LT(occluded, int(occ.size()));
  EXPECT_EQ(max_rel(mo, want.occ_in_frame), 0.0);
  ref::WeightsRef w{&want.occ_in_frame, nullptr, true};
  ref::RefTensor gb;
  double rp = ref::psi_loss(first, warped, w, half, 1.0, nullptr, &gb);
  EXPECT_NEAR(g.read("lp")[0], rp, 1e-4 * rp);
  EXPECT_LT(max_rel(g.read_grad(vwarped), gb), 1e-4);
}

TEST(LossGraph, InpaintingSourceAndMaskedPsi) {
  // L = masked_psi(I, P (1 - M), M): gradient into P through inpainting_source, none into M.
  ref::Rng rng(5);
  const int half = 2;
  Shape is{4, 3, 9, 7};
  ref::RefTensor img = rng.tensor(is, 0, 1), p = rng.tensor(is, 0, 1);
  ref::RefTensor mask = rng.tensor({is.n, 1, is.h, is.w}, 0, 1);  // soft, so gradients are not 0

  Graph g(testing::context());
  Value vi = g.input("image", is), vm = g.input("mask", {is.n, 1, is.h, is.w});
  Value vp = g.parameter("p", is);
  Value q = loss::inpainting_source(g, vp, vm);
  Value la = loss::masked_psi(g, vi, q, vm, half);
  g.keep(q, "q");
  g.keep(la, "la");
  g.backward(la);
  g.compile();
  g.upload("image", f32(img));
  g.upload("mask", f32(mask));
  g.upload("p", f32(p));
  g.run();
  ref::RefTensor rq = ref::mask_out(p, mask), gq;
  ref::WeightsRef w{&mask, nullptr, false};
  double rl = ref::psi_loss(img, rq, w, half, 1.0, nullptr, &gq);
  ref::RefTensor gp = ref::mask_out(gq, mask);  // d/dP = dL/dQ (1 - M)
  EXPECT_LT(max_rel(g.read("q"), rq), 1e-6);
  EXPECT_NEAR(g.read("la")[0], rl, 1e-4 * rl);
  EXPECT_LT(max_rel(g.read_grad(vp), gp), 1e-4);
}

TEST(LossGraph, EdgeWeightedSmoothnessGivesTheImageNoGradient) {
  // lambdas.smooth_edge (not SPEC): the image weights L_s and is a parameter here, so a
  // gradient into it would show; the flow's gradient is the weighted reference's.
  ref::Rng rng(5);
  const int half = 1;
  Shape is{2, 3, 11, 9}, fs{2, 2, 11, 9};
  ref::RefTensor img = rng.tensor(is, 0, 1), flow = rng.tensor(fs, -2, 2);
  Graph g(testing::context());
  Value vimg = g.parameter("img", is), vflow = g.parameter("flow", fs);
  Value plain = loss::smoothness(g, vflow, half);
  Value ls = loss::smoothness(g, vflow, half, vimg, 10.0f);
  g.keep(plain, "plain");
  g.keep(ls, "ls");
  g.backward(ls);
  g.compile();
  g.upload("img", f32(img));
  g.upload("flow", f32(flow));
  g.run();
  ref::RefTensor sg;
  const double rs = ref::smoothness_loss(flow, half, 1.0, &sg, &img, 10.0);
  EXPECT_NEAR(g.read("ls")[0], rs, 1e-4 * rs);
  EXPECT_LT(rs, 0.5 * ref::smoothness_loss(flow, half));  // the weights do act
  EXPECT_NEAR(g.read("plain")[0], ref::smoothness_loss(flow, half), 1e-4 * rs);
  EXPECT_LT(max_rel(g.read_grad(vflow), sg), 1e-4);
  for (float v : g.read_grad(vimg)) EXPECT_EQ(v, 0.0f);
  EXPECT_THROW(loss::smoothness(g, vflow, half, Value{}, 10.0f), std::invalid_argument);
  EXPECT_THROW(loss::smoothness(g, vflow, half, vimg, -1.0f), std::invalid_argument);
  EXPECT_THROW(loss::smoothness(g, vflow, half, g.slice_channels(vimg, 0, 2), 10.0f),
               std::invalid_argument);
}

TEST(LossGraph, RejectsBadShapes) {
  Graph g(testing::context());
  Value a = g.input("a", {4, 3, 8, 8}), b = g.input("b", {4, 3, 8, 8});
  Value m = g.input("m", {4, 2, 8, 8}), f3 = g.input("f3", {3, 2, 8, 8});
  EXPECT_THROW(loss::photometric(g, a, b, Value{}, Value{}, 1), std::invalid_argument);
  EXPECT_THROW(loss::photometric(g, a, b, m, Value{}, 2), std::invalid_argument);
  EXPECT_THROW(net::occlusion_masks(g, f3), std::invalid_argument);
  EXPECT_THROW(
      loss::census(g, g.slice_channels(a, 0, 2), g.slice_channels(b, 0, 2), Value{}, Value{}, 2),
      std::invalid_argument);
}

}  // namespace
}  // namespace occ
