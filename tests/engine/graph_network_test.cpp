// A small conv network built with the graph (strided and dilated convs, LReLU, shared
// weights, correlation, concat views, warp, mean): its loss and every parameter gradient
// against the double-precision reference composition, whose gradients are central finite
// differences in double. And a toy task: learn a fixed shift with a warp loss.
#include <gtest/gtest.h>

#include <cmath>
#include <map>

#include "engine/nn/nn.h"
#include "reference/conv2d_ref.h"
#include "reference/correlation_ref.h"
#include "reference/ref_tensor.h"
#include "reference/warp_ref.h"
#include "tests/common/test_context.h"

namespace occ {
namespace {

using ref::RefTensor;

struct Net {
  // name -> shape
  std::vector<std::pair<std::string, Shape>> params = {
      {"c1.weight", {4, 3, 3, 3}},  {"c1.bias", {1, 4, 1, 1}},    {"c2.weight", {4, 4, 1, 1}},
      {"c2.bias", {1, 4, 1, 1}},    {"c3.weight", {3, 13, 3, 3}}, {"c3.bias", {1, 3, 1, 1}},
      {"c4.weight", {2, 16, 3, 3}}, {"c4.bias", {1, 2, 1, 1}}};
};

// The reference composition in double.
double reference_loss(const std::map<std::string, RefTensor>& p, const RefTensor& x1,
                      const RefTensor& x2, const RefTensor& c) {
  ref::ConvSpec s2{3, 2, 1, true}, s1x1{1, 1, 1, true}, dil{3, 1, 2, true}, head{3, 1, 1, false};
  RefTensor a = ref::conv2d_forward(x1, p.at("c1.weight"), p.at("c1.bias"), s2);
  RefTensor b = ref::conv2d_forward(x2, p.at("c1.weight"), p.at("c1.bias"), s2);
  RefTensor corr = ref::correlation_forward(a, b, 1, true);  // 9 channels
  RefTensor red = ref::conv2d_forward(a, p.at("c2.weight"), p.at("c2.bias"), s1x1);
  Shape ts{a.s.n, 16, a.s.h, a.s.w};
  RefTensor T(ts);
  for (int n = 0; n < ts.n; ++n)
    for (int y = 0; y < ts.h; ++y)
      for (int x = 0; x < ts.w; ++x) {
        for (int k = 0; k < 9; ++k) T.at(n, k, y, x) = corr.at(n, k, y, x);
        for (int k = 0; k < 4; ++k) T.at(n, 9 + k, y, x) = red.at(n, k, y, x);
      }
  RefTensor T13(Shape{ts.n, 13, ts.h, ts.w});
  for (int n = 0; n < ts.n; ++n)
    for (int k = 0; k < 13; ++k)
      for (int y = 0; y < ts.h; ++y)
        for (int x = 0; x < ts.w; ++x) T13.at(n, k, y, x) = T.at(n, k, y, x);
  RefTensor d = ref::conv2d_forward(T13, p.at("c3.weight"), p.at("c3.bias"), dil);
  for (int n = 0; n < ts.n; ++n)
    for (int k = 0; k < 3; ++k)
      for (int y = 0; y < ts.h; ++y)
        for (int x = 0; x < ts.w; ++x) T.at(n, 13 + k, y, x) = d.at(n, k, y, x);
  RefTensor flow = ref::conv2d_forward(T, p.at("c4.weight"), p.at("c4.bias"), head);
  RefTensor wa = ref::warp_forward(a, flow);
  double s = 0;
  for (size_t i = 0; i < wa.d.size(); ++i) s += wa.d[i] * c.d[i];
  return s / double(wa.d.size());
}

TEST(GraphNetwork, LossAndGradientsMatchTheReference) {
  Context& ctx = testing::context();
  ref::Rng rng(77);
  Shape in{2, 3, 12, 10};
  RefTensor x1 = rng.tensor(in, 0, 1), x2 = rng.tensor(in, 0, 1);
  Net net;
  std::map<std::string, RefTensor> p;
  for (auto& [name, s] : net.params) p[name] = rng.tensor(s, -0.6, 0.6);
  // Large flows: scale the head so the warp moves by a few pixels.
  for (auto& v : p["c4.weight"].d) v *= 4;
  Shape as{2, 4, 6, 5};
  RefTensor c = rng.tensor(as, -1, 1);

  Graph g(ctx);
  std::map<std::string, Value> pv;
  for (auto& [name, s] : net.params) pv[name] = g.parameter(name, s);
  Value vx1 = g.input("x1", in), vx2 = g.input("x2", in), vc = g.input("c", as);
  Value a = nn::conv2d(g, vx1, pv["c1.weight"], pv["c1.bias"], {3, 2, 1, true});
  Value b = nn::conv2d(g, vx2, pv["c1.weight"], pv["c1.bias"], {3, 2, 1, true});
  Value T = g.tensor(Shape{2, 16, 6, 5}, "cat");
  nn::correlation(g, a, b, 1, true, g.slice_channels(T, 0, 9));
  nn::conv2d(g, a, pv["c2.weight"], pv["c2.bias"], {1, 1, 1, true}, g.slice_channels(T, 9, 4));
  nn::conv2d(g, g.slice_channels(T, 0, 13), pv["c3.weight"], pv["c3.bias"], {3, 1, 2, true},
             g.slice_channels(T, 13, 3));
  Value flow = nn::conv2d(g, T, pv["c4.weight"], pv["c4.bias"], {3, 1, 1, false});
  Value loss = nn::mean(g, nn::multiply(g, nn::warp(g, a, flow), vc));
  g.keep(loss, "loss");
  g.backward(loss);
  g.compile();
  for (auto& [name, s] : net.params) g.upload(name, p[name].to_float());
  g.upload("x1", x1.to_float());
  g.upload("x2", x2.to_float());
  g.upload("c", c.to_float());
  g.run();

  // Parameters as float32 values (what the GPU holds), in double.
  for (auto& [name, t] : p)
    for (auto& v : t.d) v = double(float(v));
  double want = reference_loss(p, x1, x2, c);
  double got = g.read("loss")[0];
  EXPECT_NEAR(got, want, 1e-5 * std::abs(want) + 1e-7);

  // Gradient by each parameter tensor: central differences of the double reference. A
  // float32 forward/backward of this depth agrees with the exact gradient to ~1e-5
  // relative; 1e-3 leaves room without hiding a wrong term (those are O(1) off).
  for (auto& [name, s] : net.params) {
    std::vector<double> x = p[name].d;
    auto f = [&](const std::vector<double>& v) {
      auto q = p;
      q[name].d = v;
      return reference_loss(q, x1, x2, c);
    };
    std::vector<double> fd = ref::finite_difference(f, x, 1e-6);
    std::vector<float> gpu = g.read_grad(pv[name]);
    EXPECT_LT(ref::rel_error(gpu, fd), 1e-3) << name;
  }
}

TEST(GraphNetwork, ToyShiftIsLearned) {
  // Frame 2 is frame 1 moved by (2, 1): the flow that warps frame 2 back is (2, 1). A
  // 3-layer conv net on cat(I1, I2) with the loss mean((W(I2, flow) - I1)^2) learns it.
  Context& ctx = testing::context();
  const int H = 32, W = 32;
  auto tex = [](double x, double y, int c) {
    return 0.5 + 0.2 * std::sin(0.45 * x + 0.3 * c) * std::cos(0.35 * y) +
           0.15 * std::sin(0.21 * x + 0.33 * y + c);
  };
  std::vector<float> cat(6 * H * W), i2(3 * H * W), i1(3 * H * W);
  for (int c = 0; c < 3; ++c)
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x) {
        i1[(c * H + y) * W + x] = float(tex(x, y, c));
        i2[(c * H + y) * W + x] = float(tex(x - 2, y - 1, c));
      }
  std::copy(i1.begin(), i1.end(), cat.begin());
  std::copy(i2.begin(), i2.end(), cat.begin() + 3 * H * W);

  Graph g(ctx);
  Value w1 = g.parameter("w1", {16, 6, 3, 3}), b1 = g.parameter("b1", {1, 16, 1, 1});
  Value w2 = g.parameter("w2", {16, 16, 3, 3}), b2 = g.parameter("b2", {1, 16, 1, 1});
  Value w3 = g.parameter("w3", {2, 16, 3, 3}), b3 = g.parameter("b3", {1, 2, 1, 1});
  Value x = g.input("cat", {1, 6, H, W}), vi1 = g.input("i1", {1, 3, H, W});
  Value vi2 = g.input("i2", {1, 3, H, W});
  Value h = nn::conv2d(g, x, w1, b1, {3, 1, 1, true});
  h = nn::conv2d(g, h, w2, b2, {3, 1, 2, true});
  Value flow = nn::conv2d(g, h, w3, b3, {3, 1, 1, false});
  Value d = nn::sub(g, nn::warp(g, vi2, flow), vi1);
  Value loss = nn::mean(g, nn::multiply(g, d, g.stop_gradient(d)));  // value mean(d^2)
  g.keep(loss, "loss");
  g.keep(flow, "flow");
  g.backward(loss);
  g.set_optimizer({});
  g.compile();
  ref::Rng rng(5);
  auto init = [&](const char* n, Shape s, double scale) {
    std::vector<float> v(s.numel());
    for (auto& e : v) e = float(rng.uniform(-scale, scale));
    g.upload(n, v);
  };
  init("w1", {16, 6, 3, 3}, 0.2);
  init("w2", {16, 16, 3, 3}, 0.1);
  init("w3", {2, 16, 3, 3}, 0.05);
  for (const char* n : {"b1", "b2"}) g.upload(n, std::vector<float>(16, 0.0f));
  g.upload("b3", {0.0f, 0.0f});
  g.upload("cat", cat);
  g.upload("i1", i1);
  g.upload("i2", i2);
  g.set_learning_rate(0.0f);
  g.run();
  double first = g.read("loss")[0];
  for (int step = 0; step < 200; ++step) {
    g.set_learning_rate(step < 150 ? 3e-3f : 1e-3f);
    g.run();
  }
  g.set_learning_rate(0.0f);
  g.run();
  double last = g.read("loss")[0];
  EXPECT_LT(last, 0.05 * first) << "first " << first << " last " << last;
  auto f = g.read("flow");
  double u = 0, v = 0;
  int count = 0;
  for (int y = 6; y < H - 6; ++y)
    for (int xx = 6; xx < W - 6; ++xx, ++count) {
      u += f[y * W + xx];
      v += f[H * W + y * W + xx];
    }
  EXPECT_NEAR(u / count, 2.0, 0.25);
  EXPECT_NEAR(v / count, 1.0, 0.25);
}

}  // namespace
}  // namespace occ
