#include "engine/ops/elementwise.h"

#include <fmt/format.h>

#include <algorithm>

#include "engine/ops/op_util.h"
#include "engine/runtime/kernel.h"

namespace occ::ops {
namespace {

struct AxpbyPC {
  uint32_t a_off, b_off, y_off;
  uint32_t n, c, hw;
  uint32_t a_cs, a_ns, b_cs, b_ns, y_cs, y_ns;
  uint32_t b_channels, mode, total;
  float alpha, beta, inv_hw, inv_c;
};

void launch(Recorder& rec, const char* op, const Tensor& a, float alpha, const Tensor& b,
            float beta, const Tensor& y, uint32_t mode, bool accumulate) {
  const Shape& s = a.shape();
  require(y.shape() == s, op, fmt::format("output {} != input {}", y.shape().str(), s.str()));
  require(b.n() == s.n && b.h() == s.h && b.w() == s.w && (b.c() == s.c || b.c() == 1), op,
          fmt::format("second input {} does not match {} (or broadcast 1 channel)", b.shape().str(),
                      s.str()));
  Context& ctx = rec.context();
  over_batch_slices(ctx, {a, b, y}, s.n, [&](int n0, int cnt) {
    const Tensor as = a.batch(n0, cnt), bs = b.batch(n0, cnt), ys = y.batch(n0, cnt);
    auto va = view_pc(ctx, as), vb = view_pc(ctx, bs), vy = view_pc(ctx, ys);
    // Planes of fewer than 4 workgroups' pixels in one flat range (the small levels).
    const uint64_t total = uint64_t(cnt) * s.c * s.hw();
    const bool flat = s.hw() < 1024 && total < (1u << 22);
    AxpbyPC pc{va.off,
               vb.off,
               vy.off,
               uint32_t(cnt),
               uint32_t(s.c),
               uint32_t(s.hw()),
               va.cs,
               va.ns,
               vb.cs,
               vb.ns,
               vy.cs,
               vy.ns,
               uint32_t(b.c()),
               mode,
               uint32_t(flat ? total : 0),
               alpha,
               beta,
               1.0f / float(std::max<int64_t>(1, s.hw())),
               1.0f / float(std::max(1, s.c))};
    const Kernel& k =
        ctx.kernels().get(engine_shaders()["axpby"], 4, {accumulate ? 1 : 0, flat ? 1 : 0}, 0b1011);
    // FLAT: all planes' pixels in one range; else workgroups of a plane's pixels x planes.
    rec.dispatch(k, {in_texels(as), in_texels(bs), out(ys), in_texels(accumulate ? ys : as)}, pc,
                 groups(flat ? total : uint64_t(s.hw()), 256), flat ? 1u : uint32_t(cnt * s.c));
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
