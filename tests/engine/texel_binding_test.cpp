// Uniform texel-buffer bindings (Recorder's in_texels / in_texels4): reads through views at
// unaligned tensor offsets give the tensor's values, and a binding of the wrong kind or a
// tensor that is not whole texels is refused with a message naming the kernel.
#include <gtest/gtest.h>

#include <stdexcept>
#include <string>
#include <vector>

#include "engine/ops/elementwise.h"
#include "engine/runtime/arena.h"
#include "engine/runtime/kernel.h"
#include "engine/runtime/recorder.h"
#include "engine/runtime/shader_set.h"
#include "engine/runtime/transfer.h"
#include "tests/common/test_context.h"

namespace occ {
namespace {

// conv2d_pack_input's push constants (a kernel with texel bindings, for the refusals).
struct PackPC {
  uint32_t s_off, s_cs, s_ns, y_off, y_cs, y_ns, p_off8;
  uint32_t c, h, w, ncb, hp, wp, pad;
  float inv_wp;
};

std::string what_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "";
}

// axpby reads both operands as R32F texels: 2 x (a view of `host` starting `offset` floats
// into a larger tensor), computed on ctx, as a texel-read probe that any device runs.
std::vector<float> doubled_through_texels(Context& ctx, const std::vector<float>& host,
                                          int offset) {
  Arena a(ctx, MemoryKind::Device, "texel-test");
  const int n = int(host.size());
  Tensor big = a.tensor(1, 1, 1, offset + n + 64), dst = a.tensor(1, 1, 1, n);
  Tensor src(big.buffer(), big.offset() + 4 * uint64_t(offset), Shape{1, 1, 1, n});
  upload(ctx, src, host);
  fill(ctx, dst, -99.0f);
  Recorder rec(ctx);
  ops::axpby(rec, src, 1.0f, src, 1.0f, dst);
  rec.run();
  return download(ctx, dst);
}

std::vector<float> probe_values(size_t n) {
  std::vector<float> v(n);
  for (size_t i = 0; i < n; ++i) v[i] = float(int(i % 977) - 488) / 64.0f;
  return v;
}

TEST(TexelBinding, ReadsAViewAtAnUnalignedOffset) {
  const std::vector<float> host = probe_values(105);
  const std::vector<float> got = doubled_through_texels(testing::context(), host, 13);
  for (size_t i = 0; i < host.size(); ++i) ASSERT_EQ(got[i], 2.0f * host[i]) << i;
}

TEST(TexelBinding, PastTheTexelLimitTheStorageVariantReadsTheSameValues) {
  // 67,500 texels: past the Vulkan minimum of 65,536, so a context with the minimum limits
  // binds the operands as storage buffers (axpby__storage); a context with the device's
  // own limits reads them as texels where the device holds that many.
  const std::vector<float> host = probe_values(67500);
  ContextOptions o;
  o.min_limits = 1;
  o.quiet = true;
  Context minimal(o);
  o.min_limits = 0;
  Context full(o);
  ASSERT_EQ(minimal.limits().maxTexelBufferElements, 65536u);
  const std::vector<float> storage = doubled_through_texels(minimal, host, 13);
  const std::vector<float> own = doubled_through_texels(full, host, 13);
  for (size_t i = 0; i < host.size(); ++i) {
    ASSERT_EQ(storage[i], 2.0f * host[i]) << i;
    ASSERT_EQ(own[i], 2.0f * host[i]) << i;
  }
}

TEST(TexelBinding, RefusesTheWrongKindOfBinding) {
  Context& ctx = testing::context();
  Arena a(ctx, MemoryKind::Device, "texel-test");
  Tensor t = a.tensor(1, 1, 1, 64), dst = a.tensor(1, 1, 1, 64);
  PackPC pc{};
  const Kernel& texel = ctx.kernels().get(engine_shaders()["conv2d_pack_input"], 3, {}, 0b011);
  Recorder rec(ctx);
  std::string e = what_of([&] { rec.dispatch(texel, {in(t), in_texels(t), out(dst)}, pc, 1); });
  EXPECT_NE(e.find("conv2d_pack_input"), std::string::npos) << e;
  EXPECT_NE(e.find("read as texels"), std::string::npos) << e;
  const Kernel& plain =
      ctx.kernels().get(engine_shaders()["copy_window"], 2);  // storage buffers only
  e = what_of([&] { rec.dispatch(plain, {in_texels(t), out(dst)}, pc, 1); });
  EXPECT_NE(e.find("a storage buffer"), std::string::npos) << e;
  // RGBA32F views need the tensor to start on a 4-float boundary of its binding.
  Tensor odd(t.buffer(), t.offset() + 4, Shape{1, 1, 1, 8});
  e = what_of([&] { rec.dispatch(texel, {in_texels4(odd), in_texels(t), out(dst)}, pc, 1); });
  EXPECT_NE(e.find("whole 4-float texels"), std::string::npos) << e;
}

}  // namespace
}  // namespace occ
