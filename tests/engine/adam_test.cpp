// adam.comp updates 4 elements an invocation: every element of parameters of odd sizes
// (each 4-element group mixes one parameter's values, a group past a parameter's end holds
// the 256-byte alignment's zeros) follows the AdamW formula, step after step. The large
// parameter passes the Vulkan minimum of 65,536 texels, so under OCCFLOW_MIN_LIMITS (the
// engine_staging run) the kernel's storage-buffer variant takes it.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "engine/graph/graph.h"
#include "engine/nn/nn.h"
#include "tests/common/test_context.h"

namespace occ {
namespace {

std::vector<float> values(int n, float scale, int seed) {
  std::vector<float> v(static_cast<size_t>(n));
  for (int i = 0; i < n; ++i) v[size_t(i)] = scale * float((i * 37 + seed) % 101 - 50) / 50.0f;
  return v;
}

TEST(Adam, EveryElementFollowsTheFormula) {
  Graph g(testing::context());
  const int na = 5, nb = 270'003;  // nb: past 65,536 RGBA32F texels
  Value a = g.parameter("a", Shape{1, 1, 1, na}), b = g.parameter("b", Shape{1, 1, 1, nb});
  Value xa = g.input("xa", Shape{1, 1, 1, na}), xb = g.input("xb", Shape{1, 1, 1, nb});
  // loss = sum(a * xa) + sum(b * xb): the gradient of each element is its x.
  Value loss = nn::add(g, nn::sum(g, nn::multiply(g, a, xa)), nn::sum(g, nn::multiply(g, b, xb)));
  g.backward(loss);
  const float b1 = 0.9f, b2 = 0.999f, eps = 1e-8f, wd = 0.01f;
  g.set_optimizer({b1, b2, eps, wd});
  g.compile();
  struct Param {
    const char* name;
    std::vector<float> p0, x;
  };
  const std::vector<Param> ps = {{"a", values(na, 1.5f, 3), values(na, 0.7f, 11)},
                                 {"b", values(nb, 0.4f, 5), values(nb, 2.0f, 17)}};
  for (const Param& p : ps) g.upload(p.name, p.p0);
  g.upload("xa", ps[0].x);
  g.upload("xb", ps[1].x);
  std::vector<std::vector<double>> pd(2), m(2), v(2);
  for (size_t k = 0; k < 2; ++k) {
    pd[k].assign(ps[k].p0.begin(), ps[k].p0.end());
    m[k].assign(pd[k].size(), 0.0);
    v[k].assign(pd[k].size(), 0.0);
  }
  const double lr = 0.05;
  for (int t = 1; t <= 3; ++t) {
    g.set_learning_rate(float(lr));
    g.run();
    const double bc1 = 1 - std::pow(double(b1), t), bc2 = 1 - std::pow(double(b2), t);
    for (size_t k = 0; k < 2; ++k) {
      const std::vector<float> got = g.read(ps[k].name);
      ASSERT_EQ(got.size(), pd[k].size());
      for (size_t i = 0; i < got.size(); ++i) {
        const double gr = ps[k].x[i];
        pd[k][i] *= 1 - lr * wd;
        m[k][i] = b1 * m[k][i] + (1 - b1) * gr;
        v[k][i] = b2 * v[k][i] + (1 - b2) * gr * gr;
        pd[k][i] -= lr / bc1 * m[k][i] / (std::sqrt(v[k][i]) / std::sqrt(bc2) + eps);
        ASSERT_NEAR(got[i], pd[k][i], 2e-6 * (1 + std::fabs(pd[k][i])))
            << ps[k].name << "[" << i << "], step " << t;
      }
    }
  }
  EXPECT_EQ(g.adam_step(), 3u);
}

}  // namespace
}  // namespace occ
