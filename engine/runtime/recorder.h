#pragma once
// Records dispatches into command buffers once and replays them (a static "graph").
// Work is split into named segments, one command buffer each, timed with timestamp
// queries. The recorder tracks the byte ranges each dispatch reads and writes and emits a
// barrier only before a dispatch that touches a range still being written (or writes one
// still being read).
#include <vulkan/vulkan.h>

#include <cstdint>
#include <functional>
#include <initializer_list>
#include <map>
#include <memory>
#include <string>
#include <tuple>
#include <vector>

#include "engine/runtime/kernel.h"
#include "engine/runtime/tensor.h"

namespace occ {

class Context;
class Buffer;

// A tensor derived from a source tensor (e.g. conv weights in a kernel's packed layout)
// that later dispatches of the same recording can reuse: see Recorder::derived.
struct Derived {
  Tensor tensor;
  bool fresh = false;  // just made: the caller must record the dispatch that fills it
};

struct Access {
  Tensor tensor;
  bool write = false;
  // Read through a uniform texel buffer view of this many floats a texel (1: R32_SFLOAT,
  // 4: R32G32B32A32_SFLOAT); 0: a storage buffer. On lavapipe a texel fetch is a vector
  // gather, 2-4x cheaper than a storage-buffer load (a per-lane loop with bounds checks),
  // and a view may span maxTexelBufferElements texels, far past maxStorageBufferRange.
  uint32_t texel_floats = 0;
};
inline Access in(const Tensor& t) {
  return {t, false, 0};
}
inline Access out(const Tensor& t) {
  return {t, true, 0};
}  // written (or read and written)
inline Access in_texels(const Tensor& t) {
  return {t, false, 1};
}
// The view starts at the binding's aligned start; the tensor's bind_offset must be a
// multiple of 4 floats and its extent whole texels.
inline Access in_texels4(const Tensor& t) {
  return {t, false, 4};
}

// The element offset a shader must add for `t` after binding its aligned range.
uint32_t bind_offset(const Context& ctx, const Tensor& t);

// One dispatch's GPU time (profiling mode only).
struct DispatchTime {
  std::string kernel, segment;
  double ms = 0;
  uint32_t groups = 0;  // workgroups dispatched
};

struct SegmentTime {
  std::string name;
  double ms = 0;
  uint32_t dispatches = 0;
  uint32_t barriers = 0;
  double flops = 0;  // the nominal arithmetic its ops declared (Recorder::add_flops)
};

class Recorder {
 public:
  explicit Recorder(Context& ctx);
  ~Recorder();
  Recorder(const Recorder&) = delete;
  Recorder& operator=(const Recorder&) = delete;

  Context& context() { return ctx_; }

  // Starts a new named segment (ends the current one). A first dispatch without one
  // opens a segment named "main".
  void segment(const std::string& name);

  // One dispatch. Push constants: pc_size bytes at pc (<= 128).
  void dispatch(const Kernel& k, std::initializer_list<Access> bindings, const void* pc,
                uint32_t pc_size, uint32_t gx, uint32_t gy = 1, uint32_t gz = 1);
  template <class PC>
  void dispatch(const Kernel& k, std::initializer_list<Access> bindings, const PC& pc, uint32_t gx,
                uint32_t gy = 1, uint32_t gz = 1) {
    static_assert(sizeof(PC) <= kMaxPushConstantBytes, "push constants too large");
    dispatch(k, bindings, &pc, sizeof(PC), gx, gy, gz);
  }
  // Fills the tensor's whole byte range with a float value (a transfer command).
  void fill(const Tensor& t, float value);

  // A tensor of `floats` floats derived from `src` by the caller's dispatch, shared by the
  // dispatches recorded after it under the same key (the shared decoder's weights, packed
  // once a step for its five pyramid levels). Fresh (to be filled by the caller's next
  // dispatch) on first use, and again after any dispatch or fill writes to src's bytes:
  // a derived copy never outlives its source's contents. Owned by the recorder.
  Derived derived(const Tensor& src, const std::string& key, size_t floats);

  // Declares the nominal floating-point work (2 per multiply-add) of the dispatches just
  // recorded, counted against the current segment: a run's rate is flops / time. Ops with
  // heavy arithmetic (conv2d, correlation) declare it; memory-bound ones need not.
  void add_flops(double flops);
  double flops() const { return total_flops_; }

  // Makes the writes recorded so far visible to the host once the segment that holds
  // them has run: for a caller that submits segments in parts (run(first, end)) and reads
  // results between the parts.
  void host_barrier();

  // Ends recording. Called by run() if not yet called.
  void finish();
  // Submits every segment in order and waits. May be called many times (replay).
  void run();
  // Submits segments [first, end) in order and waits.
  void run(size_t first, size_t end);
  size_t segment_count() const { return segments_.size(); }
  // Per-segment GPU time of the last run (0 where timestamps are unsupported).
  std::vector<SegmentTime> segment_times() const;
  // Per-dispatch GPU time of the last run, in recording order. Empty unless the recorder
  // was created with OCCFLOW_PROFILE_DISPATCHES=1 in the environment (a timestamp pair
  // around every dispatch; lavapipe runs dispatches one after another, so they add up).
  std::vector<DispatchTime> dispatch_times() const;
  uint32_t dispatch_count() const { return total_dispatches_; }
  uint32_t barrier_count() const { return total_barriers_; }

 private:
  struct Range {
    VkBuffer buf;
    uint64_t lo, hi;
  };
  struct Segment {
    std::string name;
    VkCommandBuffer cb = VK_NULL_HANDLE;
    // The segment's commands, written into cb at finish(): a dispatch's pipeline may still
    // be compiling on KernelCache's threads while later ones are recorded.
    std::vector<std::function<void(VkCommandBuffer)>> cmds;
    VkQueryPool queries = VK_NULL_HANDLE;
    uint32_t dispatches = 0, barriers = 0;
    double flops = 0;
  };
  struct ProbedDispatch {
    std::string kernel;
    size_t segment;
    VkQueryPool pool;
    uint32_t first_query, groups;
  };
  void ensure_segment();
  void end_segment();
  // At finish(): every segment's commands into its command buffer, in order.
  void write_command_buffers();
  void hazard_check(const std::vector<Range>& reads, const std::vector<Range>& writes);
  void barrier();
  VkDescriptorSet allocate_set(VkDescriptorSetLayout layout);
  // Whether a texel binding passes maxTexelBufferElements (then the storage variant runs).
  bool needs_storage_texels(const Kernel& k, std::initializer_list<Access> bindings) const;
  VkBufferView texel_view(VkBuffer buf, uint64_t offset, uint64_t range, uint32_t texel_floats);

  Context& ctx_;
  std::vector<Segment> segments_;
  bool open_ = false, finished_ = false, broken_ = false;
  std::vector<Range> pending_reads_, pending_writes_;
  std::vector<VkDescriptorPool> pools_;
  std::map<std::tuple<VkBuffer, uint64_t, uint64_t, uint32_t>, VkBufferView> views_;
  uint32_t sets_in_pool_ = 0;
  uint32_t total_dispatches_ = 0, total_barriers_ = 0;
  double total_flops_ = 0;
  bool ran_ = false;
  bool profile_ = false;
  std::vector<VkQueryPool> probe_pools_;
  uint32_t probe_used_ = 0;
  std::vector<ProbedDispatch> probes_;
  struct DerivedEntry {
    Range src;
    std::unique_ptr<Buffer> buf;
    bool valid = false;
  };
  std::map<std::tuple<VkBuffer, uint64_t, uint64_t, size_t, std::string>, DerivedEntry> derived_;
  void invalidate_derived(const std::vector<Range>& writes);
};

}  // namespace occ
