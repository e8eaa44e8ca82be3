#include "engine/ops/elementwise.h"

#include <fmt/format.h>

#include "engine/kernel.h"
#include "engine/ops/op_util.h"

namespace occ::ops {
namespace {

struct AxpbyPC {
  uint32_t a_off, b_off, y_off;
  uint32_t n, c, hw;
  uint32_t a_cs, a_ns, b_cs, b_ns, y_cs, y_ns;
  uint32_t b_channels, mode, accumulate;
  float alpha, beta;
};

void launch(Recorder& rec, const char* op, const Tensor& a, float alpha, const Tensor& b,
            float beta, const Tensor& y, uint32_t mode, bool accumulate) {
  const Shape& s = a.shape();
  require(y.shape() == s, op, fmt::format("output {} != input {}", y.shape().str(), s.str()));
  require(b.n() == s.n && b.h() == s.h && b.w() == s.w && (b.c() == s.c || b.c() == 1), op,
          fmt::format("second input {} does not match {} (or broadcast 1 channel)", b.shape().str(),
                      s.str()));
  Context& ctx = rec.context();
  const Kernel& k = ctx.kernels().get("axpby", 3);
  over_batch_slices(ctx, {a, b, y}, s.n, [&](int n0, int cnt) {
    const Tensor as = a.batch(n0, cnt), bs = b.batch(n0, cnt), ys = y.batch(n0, cnt);
    auto va = view_pc(ctx, as), vb = view_pc(ctx, bs), vy = view_pc(ctx, ys);
    AxpbyPC pc{va.off,          vb.off,        vy.off,
               uint32_t(cnt),   uint32_t(s.c), uint32_t(s.hw()),
               va.cs,           va.ns,         vb.cs,
               vb.ns,           vy.cs,         vy.ns,
               uint32_t(b.c()), mode,          accumulate ? 1u : 0u,
               alpha,           beta};
    rec.dispatch(k, {in(as), in(bs), out(ys)}, pc, groups(uint64_t(s.hw()), 256),
                 uint32_t(cnt) * uint32_t(s.c));
  });
}

}  // namespace

void axpby(Recorder& rec, const Tensor& a, float alpha, const Tensor& b, float beta,
           const Tensor& y, bool accumulate) {
  launch(rec, "axpby", a, alpha, b, beta, y, 0, accumulate);
}

void scale(Recorder& rec, const Tensor& a, float alpha, const Tensor& y, bool accumulate) {
  launch(rec, "scale", a, alpha, a, 0.0f, y, 0, accumulate);
}

void multiply(Recorder& rec, const Tensor& a, const Tensor& b, const Tensor& y, float alpha,
              bool accumulate) {
  launch(rec, "multiply", a, alpha, b, 0.0f, y, 1, accumulate);
}

void fill(Recorder& rec, const Tensor& y, float value) {
  if (y.contiguous()) {
    rec.fill(y, value);
    return;
  }
  // A view: y = 0 * y + value would read NaNs; use mode 0 with alpha 0 over y and beta on y
  // is also unsafe. Fill channel planes one sample at a time instead.
  for (int n = 0; n < y.n(); ++n)
    for (int c = 0; c < y.c(); ++c) rec.fill(y.batch(n, 1).channels(c, 1), value);
}

}  // namespace occ::ops
