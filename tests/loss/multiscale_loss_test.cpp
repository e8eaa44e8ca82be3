// lambdas.multiscale (not SPEC; loss/unsupervised.h): each decoded level coarser than 1/4,
// upsampled to full resolution, through the photometric and census terms. Checked on
// flows that are one constant at every level (each level's value times its factor), where
// every level's upsampled flow is the output flow exactly: the term is then 4 copies of
// the output flow's photometric and census terms, and each level's gradient sums to its
// factor times the output flow's.
#include <gtest/gtest.h>

#include "engine/graph/graph.h"
#include "loss/unsupervised.h"
#include "reference/loss_ref.h"
#include "tests/common/test_context.h"

namespace occ {
namespace {

constexpr int kHalf = 1, kH = 64, kW = 128, kRawPad = 8;
constexpr float kU = 1.5f, kV = -0.75f;  // px at full resolution: exact at every level

struct LossRun {
  float total = 0, photo = 0, census = 0, multiscale = 0;
  std::vector<std::vector<float>> level_grads;  // levels 0..3, summed per channel
  std::vector<float> flow_grad;                 // the output flow's, summed per channel
};

std::vector<float> channel_sums(const std::vector<float>& g, Shape s) {
  std::vector<float> out(2, 0.0f);
  const size_t plane = size_t(s.h) * s.w;
  for (int n = 0; n < s.n; ++n)
    for (int c = 0; c < 2; ++c)
      for (size_t i = 0; i < plane; ++i) out[c] += g[(size_t(n) * s.c + c) * plane + i];
  return out;
}

LossRun run_loss(const loss::Lambdas& lambdas) {
  ref::Rng rng(11);
  const int N2 = 2 * kHalf;
  const Shape is{N2, 3, kH, kW}, rs{N2, 3, kH + 2 * kRawPad, kW + 2 * kRawPad};
  ref::RefTensor raw = rng.tensor(rs, 0, 1);
  // The crops are the raw windows' centres; BDW warps the raw frames themselves.
  std::vector<float> first(size_t(is.n) * 3 * kH * kW), raw2 = raw.to_float();
  for (int n = 0; n < N2; ++n)
    for (int c = 0; c < 3; ++c)
      for (int y = 0; y < kH; ++y)
        for (int x = 0; x < kW; ++x)
          first[((size_t(n) * 3 + c) * kH + y) * kW + x] =
              raw2[((size_t(n) * 3 + c) * rs.h + y + kRawPad) * rs.w + x + kRawPad];

  Graph g(testing::context());
  net::ModelOutputs out;
  out.flow = g.parameter("flow", {N2, 2, kH, kW});
  for (int i = 0; i < 5; ++i) {
    net::LevelOutputs lo;
    lo.level = i;
    lo.h = kH >> (6 - i);
    lo.w = kW >> (6 - i);
    lo.U = lo.V = g.parameter(fmt::format("v{}", i), {N2, 2, lo.h, lo.w});
    out.levels.push_back(lo);
  }
  loss::LossInputs in;
  in.first = g.input("first", is);
  in.second = g.input("second", is);
  in.raw_second = g.input("raw_second", rs);
  in.p0 = g.input("p0", {N2, 2, 1, 1});
  loss::LossTerms t = loss::unsupervised_loss(g, out, in, loss::Switches{}, lambdas);
  g.keep(t.total, "total");
  g.keep(t.photo, "photo");
  g.keep(t.census, "census");
  if (t.multiscale.valid()) g.keep(t.multiscale, "multiscale");
  g.backward(t.total);
  g.compile();

  auto constant = [](Shape s, float u, float v) {
    std::vector<float> f(size_t(s.n) * 2 * s.h * s.w);
    const size_t plane = size_t(s.h) * s.w;
    for (int n = 0; n < s.n; ++n)
      for (size_t i = 0; i < plane; ++i) {
        f[(size_t(n) * 2) * plane + i] = u;
        f[(size_t(n) * 2 + 1) * plane + i] = v;
      }
    return f;
  };
  g.upload("flow", constant({N2, 2, kH, kW}, kU, kV));
  for (int i = 0; i < 5; ++i) {
    const float f = float(1 << (6 - i));
    g.upload(fmt::format("v{}", i),
             constant({N2, 2, kH >> (6 - i), kW >> (6 - i)}, kU / f, kV / f));
  }
  g.upload("first", first);
  g.upload("second", first);  // the plain warp's source (BDW is on: unused)
  g.upload("raw_second", raw2);
  g.upload("p0", std::vector<float>(size_t(N2) * 2, float(kRawPad)));
  g.run();

  LossRun r;
  r.total = g.read("total")[0];
  r.photo = g.read("photo")[0];
  r.census = g.read("census")[0];
  if (t.multiscale.valid()) r.multiscale = g.read("multiscale")[0];
  for (int i = 0; i < 4; ++i)
    r.level_grads.push_back(
        channel_sums(g.read_grad(out.levels[size_t(i)].V), {N2, 2, kH >> (6 - i), kW >> (6 - i)}));
  r.flow_grad = channel_sums(g.read_grad(out.flow), {N2, 2, kH, kW});
  return r;
}

TEST(MultiscaleLoss, IsFourCopiesOfTheOutputTermsOnAConstantFlow) {
  loss::Lambdas spec;
  spec.smooth = 0.0f;  // the flow's gradient is then the photometric and census terms' alone
  loss::Lambdas ms = spec;
  ms.multiscale = 0.5f;
  const LossRun a = run_loss(spec), b = run_loss(ms);
  // Off: no term, and no gradient reaches the coarse levels (stage 1's graph is SPEC's).
  EXPECT_EQ(a.multiscale, 0.0f);
  for (const auto& lg : a.level_grads)
    for (float v : lg) EXPECT_EQ(v, 0.0f);
  // The SPEC terms are the same with the field on.
  EXPECT_EQ(a.photo, b.photo);
  EXPECT_EQ(a.census, b.census);
  const double level = spec.photo * double(a.photo) + spec.census * double(a.census);
  EXPECT_GT(level, 0.01);
  EXPECT_NEAR(b.multiscale, 4 * level, 1e-5 * 4 * level);
  EXPECT_NEAR(b.total, a.total + 0.5 * 4 * level, 1e-5 * b.total);
  // The output flow's gradient is unchanged; each level's sums to 0.5 x its factor x the
  // output flow's photometric and census gradient.
  for (int c = 0; c < 2; ++c) {
    EXPECT_EQ(a.flow_grad[size_t(c)], b.flow_grad[size_t(c)]);
    EXPECT_GT(std::abs(a.flow_grad[size_t(c)]), 1e-4f) << c;
    for (int i = 0; i < 4; ++i) {
      const double want = 0.5 * double(1 << (6 - i)) * a.flow_grad[size_t(c)];
      EXPECT_NEAR(b.level_grads[size_t(i)][size_t(c)], want, 2e-3 * std::abs(want) + 1e-6)
          << "level " << i << " channel " << c;
    }
  }
}

}  // namespace
}  // namespace occ
