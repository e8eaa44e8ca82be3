#include "engine/runtime/recorder.h"

#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <cstdlib>
#include <cstring>
#include <stdexcept>

#include "engine/runtime/buffer.h"
#include "engine/runtime/context.h"
#include "engine/runtime/error.h"
#include "engine/runtime/shader_set.h"

namespace occ {
namespace {

constexpr uint32_t kSetsPerPool = 512;
constexpr uint32_t kMaxBindings = 16;
constexpr uint32_t kProbeQueriesPerPool = 1024;

// Binding starts satisfy both storage-buffer and texel-buffer offset alignment, so one
// bind_offset serves either kind of binding.
uint64_t alignment(const Context& ctx) {
  uint64_t a = std::max<uint64_t>(ctx.limits().minStorageBufferOffsetAlignment,
                                  ctx.limits().minTexelBufferOffsetAlignment);
  return a < 16 ? 16 : a;
}

}  // namespace

uint32_t bind_offset(const Context& ctx, const Tensor& t) {
  uint64_t a = alignment(ctx);
  return static_cast<uint32_t>((t.offset() - t.offset() / a * a) / 4);
}

Recorder::Recorder(Context& ctx) : ctx_(ctx) {
  const char* p = std::getenv("OCCFLOW_PROFILE_DISPATCHES");
  profile_ = p && *p && std::strcmp(p, "0") != 0 && ctx_.timestamps_supported();
}

Recorder::~Recorder() {
  VkDevice d = ctx_.device();
  for (auto& s : segments_) {
    if (s.cb) vkFreeCommandBuffers(d, ctx_.command_pool(), 1, &s.cb);
    if (s.queries) vkDestroyQueryPool(d, s.queries, nullptr);
  }
  for (auto p : pools_) vkDestroyDescriptorPool(d, p, nullptr);
  for (auto& [key, v] : views_) vkDestroyBufferView(d, v, nullptr);
  for (auto p : probe_pools_) vkDestroyQueryPool(d, p, nullptr);
}

void Recorder::segment(const std::string& name) {
  if (finished_) throw std::logic_error("Recorder::segment after finish()");
  end_segment();
  Segment s;
  s.name = name;
  VkCommandBufferAllocateInfo ai{};
  ai.sType = VK_STRUCTURE_TYPE_COMMAND_BUFFER_ALLOCATE_INFO;
  ai.commandPool = ctx_.command_pool();
  ai.level = VK_COMMAND_BUFFER_LEVEL_PRIMARY;
  ai.commandBufferCount = 1;
  vk_check(vkAllocateCommandBuffers(ctx_.device(), &ai, &s.cb), "vkAllocateCommandBuffers");
  if (ctx_.timestamps_supported()) {
    VkQueryPoolCreateInfo qi{};
    qi.sType = VK_STRUCTURE_TYPE_QUERY_POOL_CREATE_INFO;
    qi.queryType = VK_QUERY_TYPE_TIMESTAMP;
    qi.queryCount = 2;
    vk_check(vkCreateQueryPool(ctx_.device(), &qi, nullptr, &s.queries), "vkCreateQueryPool");
    s.cmds.push_back([q = s.queries](VkCommandBuffer cb) {
      vkCmdResetQueryPool(cb, q, 0, 2);
      vkCmdWriteTimestamp(cb, VK_PIPELINE_STAGE_TOP_OF_PIPE_BIT, q, 0);
    });
  }
  if (segments_.empty()) {
    // Results of the previous replay (or of host uploads) must be visible to this one.
    s.cmds.push_back([](VkCommandBuffer cb) {
      VkMemoryBarrier mb{};
      mb.sType = VK_STRUCTURE_TYPE_MEMORY_BARRIER;
      mb.srcAccessMask = VK_ACCESS_MEMORY_WRITE_BIT;
      mb.dstAccessMask = VK_ACCESS_MEMORY_READ_BIT | VK_ACCESS_MEMORY_WRITE_BIT;
      vkCmdPipelineBarrier(cb, VK_PIPELINE_STAGE_ALL_COMMANDS_BIT,
                           VK_PIPELINE_STAGE_ALL_COMMANDS_BIT, 0, 1, &mb, 0, nullptr, 0, nullptr);
    });
  }
  segments_.push_back(std::move(s));
  open_ = true;
}

void Recorder::ensure_segment() {
  if (finished_) throw std::logic_error("Recorder: recording after finish()");
  if (!open_) segment(segments_.empty() ? "main" : segments_.back().name + "+");
}

void Recorder::end_segment() {
  if (!open_) return;
  open_ = false;
  Segment& s = segments_.back();
  if (s.queries)
    s.cmds.push_back([q = s.queries](VkCommandBuffer cb) {
      vkCmdWriteTimestamp(cb, VK_PIPELINE_STAGE_BOTTOM_OF_PIPE_BIT, q, 1);
    });
}

void Recorder::write_command_buffers() {
  for (Segment& s : segments_) {
    VkCommandBufferBeginInfo bi{};
    bi.sType = VK_STRUCTURE_TYPE_COMMAND_BUFFER_BEGIN_INFO;
    vk_check(vkBeginCommandBuffer(s.cb, &bi), "vkBeginCommandBuffer");
    for (const auto& cmd : s.cmds) cmd(s.cb);  // waits for each pipeline as it binds it
    s.cmds.clear();
    s.cmds.shrink_to_fit();
    vk_check(vkEndCommandBuffer(s.cb), "vkEndCommandBuffer");
  }
}

void Recorder::barrier() {
  Segment& s = segments_.back();
  s.cmds.push_back([](VkCommandBuffer cb) {
    VkMemoryBarrier mb{};
    mb.sType = VK_STRUCTURE_TYPE_MEMORY_BARRIER;
    mb.srcAccessMask = VK_ACCESS_SHADER_WRITE_BIT | VK_ACCESS_TRANSFER_WRITE_BIT;
    mb.dstAccessMask = VK_ACCESS_SHADER_READ_BIT | VK_ACCESS_SHADER_WRITE_BIT |
                       VK_ACCESS_TRANSFER_READ_BIT | VK_ACCESS_TRANSFER_WRITE_BIT;
    const auto stages = VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT | VK_PIPELINE_STAGE_TRANSFER_BIT;
    vkCmdPipelineBarrier(cb, stages, stages, 0, 1, &mb, 0, nullptr, 0, nullptr);
  });
  pending_reads_.clear();
  pending_writes_.clear();
  ++s.barriers;
  ++total_barriers_;
}

void Recorder::hazard_check(const std::vector<Range>& reads, const std::vector<Range>& writes) {
  auto hit = [](const std::vector<Range>& a, const Range& r) {
    for (const auto& x : a)
      if (x.buf == r.buf && x.lo < r.hi && r.lo < x.hi) return true;
    return false;
  };
  bool hazard = false;
  for (const auto& r : reads) hazard = hazard || hit(pending_writes_, r);
  for (const auto& w : writes) hazard = hazard || hit(pending_writes_, w) || hit(pending_reads_, w);
  if (hazard) barrier();
  pending_reads_.insert(pending_reads_.end(), reads.begin(), reads.end());
  pending_writes_.insert(pending_writes_.end(), writes.begin(), writes.end());
}

VkDescriptorSet Recorder::allocate_set(VkDescriptorSetLayout layout) {
  if (pools_.empty() || sets_in_pool_ == kSetsPerPool) {
    VkDescriptorPoolSize sizes[2] = {
        {VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, kSetsPerPool * kMaxBindings},
        {VK_DESCRIPTOR_TYPE_UNIFORM_TEXEL_BUFFER, kSetsPerPool * kMaxBindings}};
    VkDescriptorPoolCreateInfo pi{};
    pi.sType = VK_STRUCTURE_TYPE_DESCRIPTOR_POOL_CREATE_INFO;
    pi.maxSets = kSetsPerPool;
    pi.poolSizeCount = 2;
    pi.pPoolSizes = sizes;
    VkDescriptorPool pool = VK_NULL_HANDLE;
    vk_check(vkCreateDescriptorPool(ctx_.device(), &pi, nullptr, &pool), "vkCreateDescriptorPool");
    pools_.push_back(pool);
    sets_in_pool_ = 0;
  }
  VkDescriptorSetAllocateInfo ai{};
  ai.sType = VK_STRUCTURE_TYPE_DESCRIPTOR_SET_ALLOCATE_INFO;
  ai.descriptorPool = pools_.back();
  ai.descriptorSetCount = 1;
  ai.pSetLayouts = &layout;
  VkDescriptorSet set = VK_NULL_HANDLE;
  vk_check(vkAllocateDescriptorSets(ctx_.device(), &ai, &set), "vkAllocateDescriptorSets");
  ++sets_in_pool_;
  return set;
}

VkBufferView Recorder::texel_view(VkBuffer buf, uint64_t offset, uint64_t range,
                                  uint32_t texel_floats) {
  auto key = std::make_tuple(buf, offset, range, texel_floats);
  if (auto it = views_.find(key); it != views_.end()) return it->second;
  VkBufferViewCreateInfo vi{};
  vi.sType = VK_STRUCTURE_TYPE_BUFFER_VIEW_CREATE_INFO;
  vi.buffer = buf;
  vi.format = texel_floats == 4 ? VK_FORMAT_R32G32B32A32_SFLOAT : VK_FORMAT_R32_SFLOAT;
  vi.offset = offset;
  vi.range = range;
  VkBufferView v = VK_NULL_HANDLE;
  vk_check(vkCreateBufferView(ctx_.device(), &vi, nullptr, &v), "vkCreateBufferView");
  views_.emplace(key, v);
  return v;
}

bool Recorder::needs_storage_texels(const Kernel& k, std::initializer_list<Access> bindings) const {
  if (!k.texel_mask || !k.shader || !k.shader->storage_variant) return false;
  const uint64_t a = alignment(ctx_);
  for (const Access& acc : bindings) {
    if (!acc.texel_floats || !acc.tensor.defined()) continue;
    const Tensor& t = acc.tensor;
    const uint64_t lo = t.offset() / a * a, hi = t.offset() + t.byte_extent();
    const uint64_t tb = 4ull * acc.texel_floats;
    if ((hi - lo + tb - 1) / tb > ctx_.limits().maxTexelBufferElements) return true;
  }
  return false;
}

void Recorder::dispatch(const Kernel& requested, std::initializer_list<Access> bindings,
                        const void* pc, uint32_t pc_size, uint32_t gx, uint32_t gy, uint32_t gz) {
  // A texel binding past maxTexelBufferElements: the shader's variant that reads the same
  // bytes from storage buffers (shader_set.h), bound as storage.
  const bool storage_texels = needs_storage_texels(requested, bindings);
  const Kernel& k = storage_texels ? ctx_.kernels().get(*requested.shader->storage_variant,
                                                        requested.bindings, requested.spec, 0)
                                   : requested;
  if (bindings.size() != k.bindings)
    throw std::invalid_argument(
        fmt::format("kernel '{}' takes {} bindings, got {}", k.name, k.bindings, bindings.size()));
  if (pc_size > kMaxPushConstantBytes)
    throw std::invalid_argument(
        fmt::format("kernel '{}': {} bytes of push constants", k.name, pc_size));
  if (gx == 0 || gy == 0 || gz == 0) return;  // empty work
  const auto& lim = ctx_.limits();
  if (gx > lim.maxComputeWorkGroupCount[0] || gy > lim.maxComputeWorkGroupCount[1] ||
      gz > lim.maxComputeWorkGroupCount[2])
    throw std::invalid_argument(fmt::format(
        "kernel '{}': dispatch {}x{}x{} exceeds the device's limits", k.name, gx, gy, gz));
  ensure_segment();
  Segment& s = segments_.back();

  const uint64_t a = alignment(ctx_);
  std::vector<VkDescriptorBufferInfo> infos;
  std::vector<VkBufferView> views(bindings.size(), VK_NULL_HANDLE);
  std::vector<Range> reads, writes;
  infos.reserve(bindings.size());
  uint32_t i = 0;
  for (const Access& acc : bindings) {
    const Tensor& t = acc.tensor;
    if (!t.defined())
      throw std::invalid_argument(fmt::format("kernel '{}': an undefined tensor bound", k.name));
    const bool declared_texel = (requested.texel_mask >> i) & 1u;
    const bool texel = declared_texel && !storage_texels;
    if (declared_texel != (acc.texel_floats != 0) || (declared_texel && acc.write))
      throw std::invalid_argument(fmt::format("kernel '{}': binding {} must be {}", k.name, i,
                                              declared_texel
                                                  ? "read as texels (in_texels / in_texels4)"
                                                  : "a storage buffer (in / out)"));
    uint64_t lo = t.offset() / a * a;
    uint64_t hi = t.offset() + t.byte_extent();
    if (hi > t.buffer()->size())
      throw std::out_of_range(fmt::format("kernel '{}': tensor {} runs past buffer '{}'", k.name,
                                          t.shape().str(), t.buffer()->label()));
    uint64_t range;
    if (declared_texel) {
      const uint64_t tb = 4ull * acc.texel_floats;
      range = std::max<uint64_t>((hi - lo + tb - 1) / tb * tb, tb);
      if ((t.offset() - lo) % tb != 0 || lo + range > t.buffer()->size())
        throw std::invalid_argument(
            fmt::format("kernel '{}': tensor {} is not whole {}-float texels", k.name,
                        t.shape().str(), acc.texel_floats));
      if (texel && range / tb > lim.maxTexelBufferElements)
        throw std::runtime_error(fmt::format(
            "kernel '{}': a texel binding of {} texels exceeds maxTexelBufferElements ({})", k.name,
            range / tb, lim.maxTexelBufferElements));
      if (texel)
        views[i] = texel_view(t.buffer()->handle(), lo, range, acc.texel_floats);
      else if (range > lim.maxStorageBufferRange)
        throw std::runtime_error(fmt::format(
            "kernel '{}': a binding of {:.1f} MiB exceeds maxStorageBufferRange ({:.1f} MiB) and "
            "{} texels maxTexelBufferElements ({})",
            k.name, range / 1048576.0, lim.maxStorageBufferRange / 1048576.0, range / tb,
            lim.maxTexelBufferElements));
    } else {
      range = std::max<uint64_t>((hi - lo + 3) / 4 * 4, 4);
      if (range > lim.maxStorageBufferRange)
        throw std::runtime_error(fmt::format(
            "kernel '{}': a binding of {:.1f} MiB exceeds maxStorageBufferRange ({:.1f} MiB)",
            k.name, range / 1048576.0, lim.maxStorageBufferRange / 1048576.0));
    }
    infos.push_back({t.buffer()->handle(), lo, range});
    (acc.write ? writes : reads).push_back({t.buffer()->handle(), lo, lo + range});
    ++i;
  }
  hazard_check(reads, writes);
  invalidate_derived(writes);

  VkDescriptorSet set = allocate_set(k.set_layout);
  std::vector<VkWriteDescriptorSet> w(infos.size());
  for (uint32_t i = 0; i < infos.size(); ++i) {
    w[i] = {};
    w[i].sType = VK_STRUCTURE_TYPE_WRITE_DESCRIPTOR_SET;
    w[i].dstSet = set;
    w[i].dstBinding = i;
    w[i].descriptorCount = 1;
    if (views[i]) {
      w[i].descriptorType = VK_DESCRIPTOR_TYPE_UNIFORM_TEXEL_BUFFER;
      w[i].pTexelBufferView = &views[i];
    } else {
      w[i].descriptorType = VK_DESCRIPTOR_TYPE_STORAGE_BUFFER;
      w[i].pBufferInfo = &infos[i];
    }
  }
  vkUpdateDescriptorSets(ctx_.device(), static_cast<uint32_t>(w.size()), w.data(), 0, nullptr);
  // Always push the full block so the validation layer never sees unset push constants.
  std::array<uint8_t, kMaxPushConstantBytes> block{};
  if (pc_size) std::memcpy(block.data(), pc, pc_size);
  s.cmds.push_back([kp = &k, set, block](VkCommandBuffer cb) {
    vkCmdBindPipeline(cb, VK_PIPELINE_BIND_POINT_COMPUTE, kp->wait());
    vkCmdBindDescriptorSets(cb, VK_PIPELINE_BIND_POINT_COMPUTE, kp->layout, 0, 1, &set, 0, nullptr);
    vkCmdPushConstants(cb, kp->layout, VK_SHADER_STAGE_COMPUTE_BIT, 0, kMaxPushConstantBytes,
                       block.data());
  });
  if (profile_) {
    if (probe_pools_.empty() || probe_used_ + 2 > kProbeQueriesPerPool) {
      VkQueryPoolCreateInfo qi{};
      qi.sType = VK_STRUCTURE_TYPE_QUERY_POOL_CREATE_INFO;
      qi.queryType = VK_QUERY_TYPE_TIMESTAMP;
      qi.queryCount = kProbeQueriesPerPool;
      VkQueryPool pool = VK_NULL_HANDLE;
      vk_check(vkCreateQueryPool(ctx_.device(), &qi, nullptr, &pool), "vkCreateQueryPool");
      probe_pools_.push_back(pool);
      probe_used_ = 0;
    }
    VkQueryPool pool = probe_pools_.back();
    s.cmds.push_back([pool, q = probe_used_, gx, gy, gz](VkCommandBuffer cb) {
      vkCmdResetQueryPool(cb, pool, q, 2);
      vkCmdWriteTimestamp(cb, VK_PIPELINE_STAGE_TOP_OF_PIPE_BIT, pool, q);
      vkCmdDispatch(cb, gx, gy, gz);
      vkCmdWriteTimestamp(cb, VK_PIPELINE_STAGE_BOTTOM_OF_PIPE_BIT, pool, q + 1);
    });
    probes_.push_back({k.name, segments_.size() - 1, pool, probe_used_, gx * gy * gz});
    probe_used_ += 2;
  } else {
    s.cmds.push_back([gx, gy, gz](VkCommandBuffer cb) { vkCmdDispatch(cb, gx, gy, gz); });
  }
  ++s.dispatches;
  ++total_dispatches_;
}

void Recorder::invalidate_derived(const std::vector<Range>& writes) {
  for (auto& [key, e] : derived_)
    for (const Range& w : writes)
      if (w.buf == e.src.buf && w.lo < e.src.hi && e.src.lo < w.hi) e.valid = false;
}

Derived Recorder::derived(const Tensor& src, const std::string& key, size_t floats) {
  if (finished_) throw std::logic_error("Recorder::derived after finish()");
  const Range r{src.buffer()->handle(), src.offset(), src.offset() + src.byte_extent()};
  // The whole source range and the size are in the key: an entry's buffer, once made, is
  // never replaced (dispatches recorded earlier bind it).
  DerivedEntry& e = derived_[std::make_tuple(r.buf, r.lo, r.hi, floats, key)];
  const bool fresh = !e.valid;
  if (!e.buf)
    e.buf = std::make_unique<Buffer>(ctx_, 4 * std::max<size_t>(floats, 1), MemoryKind::Device,
                                     "derived:" + key);
  e.src = r;
  e.valid = true;
  return {Tensor(e.buf.get(), 0, Shape{1, 1, 1, int(std::max<size_t>(floats, 1))}), fresh};
}

void Recorder::fill(const Tensor& t, float value) {
  ensure_segment();
  uint64_t lo = t.offset(), size = t.byte_extent();
  if (size != 4 * uint64_t(t.numel()))
    throw std::invalid_argument("Recorder::fill needs a tensor whose elements are dense in memory");
  if (size == 0) return;
  hazard_check({}, {{t.buffer()->handle(), lo, lo + size}});
  invalidate_derived({{t.buffer()->handle(), lo, lo + size}});
  uint32_t bits;
  std::memcpy(&bits, &value, 4);
  segments_.back().cmds.push_back([buf = t.buffer()->handle(), lo, size, bits](VkCommandBuffer cb) {
    vkCmdFillBuffer(cb, buf, lo, size, bits);
  });
}

void Recorder::host_barrier() {
  if (finished_) throw std::logic_error("Recorder::host_barrier after finish()");
  ensure_segment();
  segments_.back().cmds.push_back([](VkCommandBuffer cb) {
    VkMemoryBarrier mb{};
    mb.sType = VK_STRUCTURE_TYPE_MEMORY_BARRIER;
    mb.srcAccessMask = VK_ACCESS_SHADER_WRITE_BIT | VK_ACCESS_TRANSFER_WRITE_BIT;
    mb.dstAccessMask = VK_ACCESS_HOST_READ_BIT | VK_ACCESS_TRANSFER_READ_BIT;
    vkCmdPipelineBarrier(cb, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT | VK_PIPELINE_STAGE_TRANSFER_BIT,
                         VK_PIPELINE_STAGE_HOST_BIT | VK_PIPELINE_STAGE_TRANSFER_BIT, 0, 1, &mb, 0,
                         nullptr, 0, nullptr);
  });
}

void Recorder::finish() {
  if (finished_) return;
  host_barrier();  // the last writes, visible to the host before run() returns
  end_segment();
  finished_ = true;
  try {
    write_command_buffers();
  } catch (...) {
    broken_ = true;  // a pipeline failed to build: the command buffers are incomplete
    throw;
  }
}

void Recorder::run() {
  finish();
  run(0, segments_.size());
}

void Recorder::run(size_t first, size_t end) {
  finish();
  if (broken_)
    throw std::logic_error("Recorder::run: the recording failed (a pipeline did not build)");
  if (first > end || end > segments_.size())
    throw std::out_of_range("Recorder::run: segment range out of range");
  std::vector<VkCommandBuffer> cbs;
  for (size_t i = first; i < end; ++i) cbs.push_back(segments_[i].cb);
  if (!cbs.empty()) ctx_.submit_and_wait(cbs);
  ran_ = true;
}

std::vector<DispatchTime> Recorder::dispatch_times() const {
  std::vector<DispatchTime> out;
  if (!ran_) return out;
  for (const auto& p : probes_) {
    uint64_t ts[2] = {0, 0};
    DispatchTime t{p.kernel, segments_[p.segment].name, 0.0, p.groups};
    if (vkGetQueryPoolResults(ctx_.device(), p.pool, p.first_query, 2, sizeof ts, ts, 8,
                              VK_QUERY_RESULT_64_BIT | VK_QUERY_RESULT_WAIT_BIT) == VK_SUCCESS)
      t.ms = double(ts[1] - ts[0]) * ctx_.timestamp_period_ns() * 1e-6;
    out.push_back(t);
  }
  return out;
}

void Recorder::add_flops(double flops) {
  if (finished_) throw std::logic_error("Recorder::add_flops after finish()");
  ensure_segment();
  segments_.back().flops += flops;
  total_flops_ += flops;
}

std::vector<SegmentTime> Recorder::segment_times() const {
  std::vector<SegmentTime> out;
  for (const auto& s : segments_) {
    SegmentTime t{s.name, 0.0, s.dispatches, s.barriers, s.flops};
    if (ran_ && s.queries) {
      uint64_t ts[2] = {0, 0};
      if (vkGetQueryPoolResults(ctx_.device(), s.queries, 0, 2, sizeof ts, ts, 8,
                                VK_QUERY_RESULT_64_BIT | VK_QUERY_RESULT_WAIT_BIT) == VK_SUCCESS)
        t.ms = double(ts[1] - ts[0]) * ctx_.timestamp_period_ns() * 1e-6;
    }
    out.push_back(t);
  }
  return out;
}

}  // namespace occ
