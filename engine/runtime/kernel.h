#pragma once
// Compute pipelines made from the embedded SPIR-V (a ShaderBlob of some library's
// ShaderSet), keyed by shader, specialization
// constants (constant_id 0, 1, ... in order), binding count and texel mask. Every kernel
// binds `bindings` buffers at set 0, bindings 0..n-1: storage buffers, except those whose
// bit is set in `texel_mask`, which are uniform texel buffers (`samplerBuffer` in GLSL,
// bound with Recorder's in_texels / in_texels4). It takes up to 128 bytes of push constants.
#include <vulkan/vulkan.h>

#include <cstdint>
#include <future>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <tuple>
#include <vector>

namespace occ {

struct ShaderBlob;

constexpr uint32_t kMaxPushConstantBytes = 128;

struct Kernel {
  std::string name;
  const ShaderBlob* shader = nullptr;
  std::vector<int32_t> spec;
  uint32_t bindings = 0;
  double build_ms = 0;      // vkCreateComputePipelines' time (set when built)
  uint32_t texel_mask = 0;  // bit i: binding i is a uniform texel buffer
  VkDescriptorSetLayout set_layout = VK_NULL_HANDLE;
  VkPipelineLayout layout = VK_NULL_HANDLE;
  // Built on the cache's task pool: wait() blocks until it is made (rethrowing a failed
  // build's VulkanError) and returns it. The recorder calls it when it writes the command
  // buffer, so that pipelines compile side by side while recording goes on.
  VkPipeline wait() const;

 private:
  friend class KernelCache;
  VkPipeline pipeline_ = VK_NULL_HANDLE;
  std::shared_future<void> built_;
};

class TaskPool;

class KernelCache {
 public:
  // Pipelines of `device`, created through `pipeline_cache` (may be VK_NULL_HANDLE) on
  // `threads` threads (0: one a core).
  KernelCache(VkDevice device, VkPipelineCache pipeline_cache, unsigned threads = 0);
  ~KernelCache();  // waits for the builds in flight
  const Kernel& get(const ShaderBlob& shader, uint32_t bindings,
                    const std::vector<int32_t>& spec = {}, uint32_t texel_mask = 0);
  size_t size() const { return kernels_.size(); }
  // Every kernel made so far with its build time (waiting for the builds in flight),
  // slowest first: where a graph's build goes (occflow bench --pipelines).
  struct BuildTime {
    std::string name;
    std::vector<int32_t> spec;
    double ms;
  };
  std::vector<BuildTime> build_times();

 private:
  using Key = std::tuple<const ShaderBlob*, uint32_t, std::vector<int32_t>, uint32_t>;
  VkDevice device_;
  VkPipelineCache pipeline_cache_;
  std::map<Key, std::unique_ptr<Kernel>> kernels_;
  std::map<const ShaderBlob*, VkShaderModule> modules_;
  std::mutex mutex_;
  std::unique_ptr<TaskPool> pool_;  // last member: joined first, while the rest is alive
};

}  // namespace occ
