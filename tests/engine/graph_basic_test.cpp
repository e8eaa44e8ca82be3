// Graph mechanics on elementwise ops: gradient accumulation (first writer overwrites,
// later add), views into a concat tensor, zero gradients for unreached parameters,
// replay, stop_gradient, memory reuse.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <limits>

#include "engine/graph/graph.h"
#include "engine/nn/nn.h"
#include "tests/common/test_context.h"

namespace occ {
namespace {

TEST(Graph, GradientsOfAFanOut) {
  // loss = (p * x) * x2 + 3 p * x2 -> dloss/dp = x*x2 + 3*x2 (p used twice: accumulate).
  Graph g(testing::context());
  Shape one{1, 1, 1, 1};
  Value p = g.parameter("p", one), q = g.parameter("unused", one);
  Value x = g.input("x", one), x2 = g.input("x2", one);
  Value a = nn::multiply(g, nn::multiply(g, p, x), x2);
  Value b = nn::multiply(g, nn::scale(g, p, 3.0f), x2);
  Value loss = nn::add(g, a, b);
  (void)q;
  g.keep(loss, "loss");
  g.backward(loss);
  g.compile();
  g.upload("p", {2.0f});
  g.upload("unused", {7.0f});
  g.upload("x", {5.0f});
  g.upload("x2", {-1.5f});
  for (int rep = 0; rep < 2; ++rep) {  // replay: gradients overwrite, never pile up
    g.run();
    EXPECT_FLOAT_EQ(g.read("loss")[0], 2 * 5 * -1.5f + 3 * 2 * -1.5f);
    EXPECT_FLOAT_EQ(g.read_grad(p)[0], 5 * -1.5f + 3 * -1.5f);
    EXPECT_FLOAT_EQ(g.read_grad(q)[0], 0.0f);
  }
}

TEST(Graph, ConcatViewsAndPartialGradients) {
  // cat = [2 pa | pb | pc] written through channel views; loss = cat0 * cat1 reads two
  // disjoint views of one tensor. pc's channel is never read: its gradient must be 0.
  Graph g(testing::context());
  Shape one{1, 1, 1, 1};
  Value pa = g.parameter("pa", one), pb = g.parameter("pb", one), pc = g.parameter("pc", one);
  Value cat = g.tensor(Shape{1, 3, 1, 1}, "cat");
  nn::copy_into(g, nn::scale(g, pa, 2.0f), g.slice_channels(cat, 0, 1));
  nn::copy_into(g, pb, g.slice_channels(cat, 1, 1));
  nn::copy_into(g, pc, g.slice_channels(cat, 2, 1));
  Value loss = nn::multiply(g, g.slice_channels(cat, 0, 1), g.slice_channels(cat, 1, 1));
  g.keep(loss, "loss");
  g.backward(loss);
  g.compile();
  g.upload("pa", {1.5f});
  g.upload("pb", {-4.0f});
  g.upload("pc", {9.0f});
  g.run();
  EXPECT_FLOAT_EQ(g.read("loss")[0], 2 * 1.5f * -4.0f);
  EXPECT_FLOAT_EQ(g.read_grad(pa)[0], 2 * -4.0f);
  EXPECT_FLOAT_EQ(g.read_grad(pb)[0], 2 * 1.5f);
  EXPECT_FLOAT_EQ(g.read_grad(pc)[0], 0.0f);
}

TEST(Graph, StopGradientAndUnusedInputs) {
  Graph g(testing::context());
  Shape one{1, 1, 1, 1};
  Value p = g.parameter("p", one);
  Value x = g.input("x", one);
  Value y = nn::multiply(g, p, x);
  Value loss = nn::multiply(g, y, g.stop_gradient(y));  // d/dp = x * y (one path only)
  g.backward(loss);
  g.compile();
  g.upload("p", {3.0f});
  g.upload("x", {2.0f});
  g.run();
  EXPECT_FLOAT_EQ(g.read_grad(p)[0], 2.0f * 6.0f);
}

TEST(Graph, AdamMatchesTheFormula) {
  Graph g(testing::context());
  Shape one{1, 1, 1, 1};
  Value p = g.parameter("p", one);
  Value x = g.input("x", one);
  Value loss = nn::multiply(g, p, x);  // dloss/dp = x
  g.backward(loss);
  g.set_optimizer({0.9f, 0.999f, 1e-8f, 0.01f});
  g.compile();
  g.upload("p", {1.0f});
  g.upload("x", {0.5f});
  double pd = 1.0, m = 0, v = 0;
  for (int t = 1; t <= 5; ++t) {
    g.set_learning_rate(0.1f);
    g.run();
    double gr = 0.5, lr = 0.1;
    pd *= 1 - lr * 0.01;
    m = 0.9 * m + 0.1 * gr;
    v = 0.999 * v + 0.001 * gr * gr;
    double bc1 = 1 - std::pow(0.9, t), bc2 = 1 - std::pow(0.999, t);
    pd -= lr / bc1 * m / (std::sqrt(v) / std::sqrt(bc2) + 1e-8);
    EXPECT_NEAR(g.read("p")[0], pd, 1e-6) << "step " << t;
  }
  EXPECT_EQ(g.adam_step(), 5u);
  EXPECT_TRUE(g.last_step_finite());
  EXPECT_NEAR(g.last_grad_norm(), 0.5, 1e-7);
}

TEST(Graph, NonFiniteGradientSkipsTheUpdate) {
  Graph g(testing::context());
  Shape one{1, 1, 1, 1};
  Value p = g.parameter("p", one);
  Value x = g.input("x", one);
  g.backward(nn::multiply(g, p, x));
  g.set_optimizer({});
  g.compile();
  g.upload("p", {1.0f});
  g.upload("x", {std::numeric_limits<float>::quiet_NaN()});
  g.set_learning_rate(0.1f);
  g.run();
  EXPECT_FALSE(g.last_step_finite());
  EXPECT_EQ(g.read("p")[0], 1.0f);
  EXPECT_EQ(g.adam_step(), 0u);
}

TEST(Graph, MemoryIsReused) {
  // A long chain of scales: each intermediate dies right after use, so the planned peak
  // stays a few tensors while the naive total grows with the chain.
  Graph g(testing::context());
  Shape s{1, 8, 32, 32};
  Value v = g.input("x", s);
  for (int i = 0; i < 20; ++i) v = nn::scale(g, v, 1.01f);
  g.keep(v, "y");
  g.compile();
  auto r = g.memory_report();
  EXPECT_GE(r.planned_naive, 19u * 4 * s.numel());
  EXPECT_LE(r.planned_peak, 3u * 4 * s.numel());
  std::vector<float> x(s.numel(), 1.0f);
  g.upload("x", x);
  g.run();
  EXPECT_NEAR(g.read("y")[100], std::pow(1.01, 20), 1e-5);
}

TEST(Graph, DispatchProfileTimesEveryDispatch) {
  // Off by default: no per-dispatch queries. On (at compile): one row per dispatch, in
  // recording order, named after its kernel, inside the graph's segments.
  auto chain = [](Graph& g) {
    Value v = g.input("x", {1, 4, 16, 16});
    for (int i = 0; i < 3; ++i) v = nn::scale(g, v, 2.0f);
    g.keep(v, "y");
    g.compile();
    g.upload("x", std::vector<float>(4 * 16 * 16, 1.0f));
    g.run();
    EXPECT_FLOAT_EQ(g.read("y")[7], 8.0f);
  };
  Graph plain(testing::context());
  chain(plain);
  EXPECT_TRUE(plain.dispatch_times().empty());
  setenv("OCCFLOW_PROFILE_DISPATCHES", "1", 1);
  Graph probed(testing::context());
  chain(probed);
  unsetenv("OCCFLOW_PROFILE_DISPATCHES");
  auto d = probed.dispatch_times();
  if (!testing::context().timestamps_supported()) {  // profiling needs timestamps: stays off
    EXPECT_TRUE(d.empty());
    return;
  }
  ASSERT_GE(d.size(), 3u);
  double segs = 0;
  for (const auto& s : probed.segment_times()) segs += s.ms;
  double sum = 0;
  for (const auto& t : d) {
    EXPECT_FALSE(t.kernel.empty());
    EXPECT_FALSE(t.segment.empty());
    EXPECT_GE(t.ms, 0.0);
    EXPECT_GT(t.groups, 0u);
    sum += t.ms;
  }
  EXPECT_LE(sum, segs * 1.01 + 0.05);  // dispatches run inside the segments' time
}

}  // namespace
}  // namespace occ
