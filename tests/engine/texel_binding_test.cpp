// Uniform texel-buffer bindings (Recorder's in_texels / in_texels4): reads through views at
// unaligned tensor offsets give the tensor's values, and a binding of the wrong kind or a
// tensor that is not whole texels is refused with a message naming the kernel.
#include <gtest/gtest.h>

#include <stdexcept>
#include <string>
#include <vector>

#include "engine/runtime/arena.h"
#include "engine/runtime/kernel.h"
#include "engine/runtime/recorder.h"
#include "engine/runtime/shader_set.h"
#include "engine/runtime/transfer.h"
#include "tests/common/test_context.h"

namespace occ {
namespace {

// conv2d_pack_input reads its source and LReLU operand as R32F texels: with pad 0, up 1
// and no LReLU it copies channels into 8-channel pixels (one workgroup: 35 pixels, one
// image, one channel block), which makes it a texel-read probe.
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

TEST(TexelBinding, ReadsAViewAtAnUnalignedOffset) {
  Context& ctx = testing::context();
  if (!ctx.shader_int64()) GTEST_SKIP() << "conv2d_pack_input needs shaderInt64";
  Arena a(ctx, MemoryKind::Device, "texel-test");
  const int c = 3, h = 5, w = 7;
  Tensor big = a.tensor(1, 1, 1, 1000), dst = a.tensor(1, 1, 1, 8 * h * w);
  Tensor src(big.buffer(), big.offset() + 4 * 13, Shape{1, c, h, w});  // 13 floats in
  std::vector<float> host(c * h * w);
  for (size_t i = 0; i < host.size(); ++i) host[i] = 0.25f * float(i) - 3.0f;
  upload(ctx, src, host);
  fill(ctx, dst, -99.0f);
  Recorder rec(ctx);
  PackPC pc{bind_offset(ctx, src),
            uint32_t(h * w),
            uint32_t(c * h * w),
            bind_offset(ctx, src),
            uint32_t(h * w),
            uint32_t(c * h * w),
            bind_offset(ctx, dst) / 8,
            uint32_t(c),
            uint32_t(h),
            uint32_t(w),
            1,
            uint32_t(h),
            uint32_t(w),
            0,
            1.0f / float(w)};
  const Kernel& k = ctx.kernels().get(engine_shaders()["conv2d_pack_input"], 3, {}, 0b011);
  rec.dispatch(k, {in_texels(src), in_texels(src), out(dst)}, pc, 1, 1);
  rec.run();
  std::vector<float> got = download(ctx, dst);
  for (int px = 0; px < h * w; ++px)
    for (int ch = 0; ch < 8; ++ch)
      ASSERT_EQ(got[8 * px + ch], ch < c ? host[ch * h * w + px] : 0.0f) << px << " " << ch;
}

// Packs `host` (c x h x w) with conv2d_pack_input on ctx and returns the packed pixels.
std::vector<float> pack_probe(Context& ctx, const std::vector<float>& host, int c, int h, int w) {
  Arena a(ctx, MemoryKind::Device, "texel-test");
  Tensor src = a.tensor(1, c, h, w), dst = a.tensor(1, 1, 1, 8 * h * w);
  upload(ctx, src, host);
  fill(ctx, dst, -99.0f);
  Recorder rec(ctx);
  PackPC pc{bind_offset(ctx, src),
            uint32_t(h * w),
            uint32_t(c * h * w),
            bind_offset(ctx, src),
            uint32_t(h * w),
            uint32_t(c * h * w),
            bind_offset(ctx, dst) / 8,
            uint32_t(c),
            uint32_t(h),
            uint32_t(w),
            1,
            uint32_t(h),
            uint32_t(w),
            0,
            1.0f / float(w)};
  const Kernel& k = ctx.kernels().get(engine_shaders()["conv2d_pack_input"], 3, {}, 0b011);
  rec.dispatch(k, {in_texels(src), in_texels(src), out(dst)}, pc, uint32_t((h * w + 63) / 64), 1);
  rec.run();
  return download(ctx, dst);
}

TEST(TexelBinding, PastTheTexelLimitTheStorageVariantReadsTheSameValues) {
  // 3 x 150 x 150 = 67,500 texels: past the Vulkan minimum of 65,536, so a context with the
  // minimum limits binds the source as a storage buffer (conv2d_pack_input__storage).
  const int c = 3, h = 150, w = 150;
  std::vector<float> host(size_t(c) * h * w);
  for (size_t i = 0; i < host.size(); ++i) host[i] = float(int(i % 977) - 488) / 64.0f;
  ContextOptions o;
  o.min_limits = 1;
  o.quiet = true;
  Context minimal(o);
  o.min_limits = 0;
  Context full(o);
  if (!full.shader_int64()) GTEST_SKIP() << "conv2d_pack_input needs shaderInt64";
  if (full.limits().maxTexelBufferElements <= uint32_t(host.size()))
    GTEST_SKIP() << "the device's own texel limit (" << full.limits().maxTexelBufferElements
                 << ") does not hold the probe as texels";
  ASSERT_EQ(minimal.limits().maxTexelBufferElements, 65536u);
  const std::vector<float> texels = pack_probe(full, host, c, h, w);
  const std::vector<float> storage = pack_probe(minimal, host, c, h, w);
  ASSERT_EQ(texels.size(), storage.size());
  for (int px = 0; px < h * w; ++px)
    for (int ch = 0; ch < 8; ++ch) {
      const float want = ch < c ? host[size_t(ch) * h * w + px] : 0.0f;
      ASSERT_EQ(texels[8 * px + ch], want) << px << " " << ch;
      ASSERT_EQ(storage[8 * px + ch], want) << px << " " << ch;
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
