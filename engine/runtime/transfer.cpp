#include "engine/runtime/transfer.h"

#include <fmt/format.h>

#include <cstring>
#include <stdexcept>

#include "engine/runtime/buffer.h"
#include "engine/runtime/context.h"
#include "engine/runtime/error.h"

namespace occ {
namespace {

// Visits every contiguous run (one H*W plane, or the whole tensor when contiguous).
template <class F>
void for_each_plane(const Tensor& t, F&& f) {
  if (t.contiguous()) {
    f(t.offset(), 0, t.numel());
    return;
  }
  int64_t hw = t.shape().hw(), k = 0;
  for (int n = 0; n < t.n(); ++n)
    for (int c = 0; c < t.c(); ++c, ++k)
      f(t.offset() + 4 * uint64_t(n * t.nstride() + c * t.cstride()), k * hw, hw);
}

void copy_buffer(Context& ctx, VkBuffer src, uint64_t src_off, VkBuffer dst, uint64_t dst_off,
                 uint64_t bytes) {
  VkCommandBuffer cb = ctx.begin_one_shot();
  VkBufferCopy region{src_off, dst_off, bytes};
  vkCmdCopyBuffer(cb, src, dst, 1, &region);
  VkMemoryBarrier mb{};
  mb.sType = VK_STRUCTURE_TYPE_MEMORY_BARRIER;
  mb.srcAccessMask = VK_ACCESS_TRANSFER_WRITE_BIT;
  mb.dstAccessMask = VK_ACCESS_HOST_READ_BIT | VK_ACCESS_SHADER_READ_BIT;
  vkCmdPipelineBarrier(cb, VK_PIPELINE_STAGE_TRANSFER_BIT,
                       VK_PIPELINE_STAGE_HOST_BIT | VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, 0, 1, &mb,
                       0, nullptr, 0, nullptr);
  ctx.end_one_shot(cb);
}

void check(const Tensor& t) {
  if (!t.defined()) throw std::invalid_argument("transfer to or from an undefined tensor");
  if (t.offset() + t.byte_extent() > t.buffer()->size())
    throw std::out_of_range(fmt::format("tensor {} at byte {} runs past its buffer '{}'",
                                        t.shape().str(), t.offset(), t.buffer()->label()));
}

}  // namespace

void upload(Context& ctx, const Tensor& t, const float* host) {
  check(t);
  if (auto* base = static_cast<char*>(t.buffer()->mapped())) {
    for_each_plane(t, [&](uint64_t off, int64_t k, int64_t len) {
      std::memcpy(base + off, host + k, 4 * len);
    });
    return;
  }
  Buffer staging(ctx, 4 * uint64_t(t.numel()), MemoryKind::Host, "upload staging");
  std::memcpy(staging.mapped(), host, 4 * t.numel());
  for_each_plane(t, [&](uint64_t off, int64_t k, int64_t len) {
    copy_buffer(ctx, staging.handle(), 4 * k, t.buffer()->handle(), off, 4 * len);
  });
}

void upload(Context& ctx, const Tensor& t, const std::vector<float>& host) {
  if (int64_t(host.size()) != t.numel())
    throw std::invalid_argument(fmt::format("upload of {} values into a tensor of {} ({})",
                                            host.size(), t.numel(), t.shape().str()));
  upload(ctx, t, host.data());
}

void download(Context& ctx, const Tensor& t, float* host) {
  check(t);
  if (auto* base = static_cast<const char*>(t.buffer()->mapped())) {
    for_each_plane(t, [&](uint64_t off, int64_t k, int64_t len) {
      std::memcpy(host + k, base + off, 4 * len);
    });
    return;
  }
  Buffer staging(ctx, 4 * uint64_t(t.numel()), MemoryKind::Host, "download staging");
  for_each_plane(t, [&](uint64_t off, int64_t k, int64_t len) {
    copy_buffer(ctx, t.buffer()->handle(), off, staging.handle(), 4 * k, 4 * len);
  });
  std::memcpy(host, staging.mapped(), 4 * t.numel());
}

std::vector<float> download(Context& ctx, const Tensor& t) {
  std::vector<float> v(t.numel());
  download(ctx, t, v.data());
  return v;
}

void fill(Context& ctx, const Tensor& t, float value) {
  std::vector<float> v(t.numel(), value);
  upload(ctx, t, v);
}

void zero_buffer(Context& ctx, Buffer& b) {
  if (void* p = b.mapped()) {
    std::memset(p, 0, b.size());
    return;
  }
  VkCommandBuffer cb = ctx.begin_one_shot();
  vkCmdFillBuffer(cb, b.handle(), 0, VK_WHOLE_SIZE, 0);
  ctx.end_one_shot(cb);
}

}  // namespace occ
