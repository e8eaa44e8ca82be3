#include "engine/runtime/kernel.h"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <stdexcept>

#include "engine/runtime/error.h"
#include "engine/runtime/shader_set.h"
#include "engine/runtime/task_pool.h"

namespace occ {

VkPipeline Kernel::wait() const {
  if (built_.valid()) built_.get();  // rethrows the build's error
  return pipeline_;
}

KernelCache::KernelCache(VkDevice device, VkPipelineCache pipeline_cache, unsigned threads)
    : device_(device),
      pipeline_cache_(pipeline_cache),
      pool_(std::make_unique<TaskPool>(threads)) {}

KernelCache::~KernelCache() {
  pool_.reset();  // every queued build finishes first
  VkDevice d = device_;
  for (auto& [key, k] : kernels_) {
    if (k->pipeline_) vkDestroyPipeline(d, k->pipeline_, nullptr);
    vkDestroyPipelineLayout(d, k->layout, nullptr);
    vkDestroyDescriptorSetLayout(d, k->set_layout, nullptr);
  }
  for (auto& [name, m] : modules_) vkDestroyShaderModule(d, m, nullptr);
}

const Kernel& KernelCache::get(const ShaderBlob& shader, uint32_t bindings,
                               const std::vector<int32_t>& spec, uint32_t texel_mask) {
  std::lock_guard<std::mutex> lock(mutex_);
  Key key{&shader, bindings, spec, texel_mask};
  if (auto it = kernels_.find(key); it != kernels_.end()) return *it->second;
  VkDevice d = device_;

  VkShaderModule module = VK_NULL_HANDLE;
  if (auto it = modules_.find(&shader); it != modules_.end()) {
    module = it->second;
  } else {
    VkShaderModuleCreateInfo mi{};
    mi.sType = VK_STRUCTURE_TYPE_SHADER_MODULE_CREATE_INFO;
    mi.codeSize = shader.word_count * 4;
    mi.pCode = shader.words;
    vk_check(vkCreateShaderModule(d, &mi, nullptr, &module), "vkCreateShaderModule");
    modules_[&shader] = module;
  }

  auto k = std::make_unique<Kernel>();
  k->name = shader.name;
  k->shader = &shader;
  k->spec = spec;
  k->bindings = bindings;
  k->texel_mask = texel_mask;
  std::vector<VkDescriptorSetLayoutBinding> binds(bindings);
  for (uint32_t i = 0; i < bindings; ++i) {
    binds[i].binding = i;
    binds[i].descriptorType = (texel_mask >> i) & 1u ? VK_DESCRIPTOR_TYPE_UNIFORM_TEXEL_BUFFER
                                                     : VK_DESCRIPTOR_TYPE_STORAGE_BUFFER;
    binds[i].descriptorCount = 1;
    binds[i].stageFlags = VK_SHADER_STAGE_COMPUTE_BIT;
  }
  VkDescriptorSetLayoutCreateInfo li{};
  li.sType = VK_STRUCTURE_TYPE_DESCRIPTOR_SET_LAYOUT_CREATE_INFO;
  li.bindingCount = bindings;
  li.pBindings = binds.data();
  vk_check(vkCreateDescriptorSetLayout(d, &li, nullptr, &k->set_layout),
           "vkCreateDescriptorSetLayout");
  VkPushConstantRange pcr{VK_SHADER_STAGE_COMPUTE_BIT, 0, kMaxPushConstantBytes};
  VkPipelineLayoutCreateInfo pli{};
  pli.sType = VK_STRUCTURE_TYPE_PIPELINE_LAYOUT_CREATE_INFO;
  pli.setLayoutCount = 1;
  pli.pSetLayouts = &k->set_layout;
  pli.pushConstantRangeCount = 1;
  pli.pPushConstantRanges = &pcr;
  vk_check(vkCreatePipelineLayout(d, &pli, nullptr, &k->layout), "vkCreatePipelineLayout");

  // The build runs on the pool; what it reads lives in the kernel (spec) or as long as
  // the cache (module, layout, pipeline cache).
  Kernel* kp = k.get();
  auto done = std::make_shared<std::promise<void>>();
  kp->built_ = done->get_future().share();
  pool_->submit([this, kp, module, done] {
    try {
      std::vector<VkSpecializationMapEntry> entries(kp->spec.size());
      for (uint32_t i = 0; i < kp->spec.size(); ++i) entries[i] = {i, i * 4, 4};
      VkSpecializationInfo si{static_cast<uint32_t>(entries.size()), entries.data(),
                              kp->spec.size() * 4, kp->spec.data()};
      VkComputePipelineCreateInfo ci{};
      ci.sType = VK_STRUCTURE_TYPE_COMPUTE_PIPELINE_CREATE_INFO;
      ci.stage.sType = VK_STRUCTURE_TYPE_PIPELINE_SHADER_STAGE_CREATE_INFO;
      ci.stage.stage = VK_SHADER_STAGE_COMPUTE_BIT;
      ci.stage.module = module;
      ci.stage.pName = "main";
      ci.stage.pSpecializationInfo = kp->spec.empty() ? nullptr : &si;
      ci.layout = kp->layout;
      VkPipeline p = VK_NULL_HANDLE;
      const auto t0 = std::chrono::steady_clock::now();
      VkResult r = vkCreateComputePipelines(device_, pipeline_cache_, 1, &ci, nullptr, &p);
      if (r != VK_SUCCESS)
        throw VulkanError(r, fmt::format("creating the pipeline for shader '{}'", kp->name));
      kp->pipeline_ = p;
      kp->build_ms =
          std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
      done->set_value();
    } catch (...) {
      done->set_exception(std::current_exception());
    }
  });
  const Kernel& ref = *k;
  kernels_.emplace(std::move(key), std::move(k));
  return ref;
}

std::vector<KernelCache::BuildTime> KernelCache::build_times() {
  std::lock_guard<std::mutex> lock(mutex_);
  std::vector<BuildTime> v;
  for (auto& [key, k] : kernels_) {
    k->wait();
    v.push_back({k->name, k->spec, k->build_ms});
  }
  std::stable_sort(v.begin(), v.end(),
                   [](const BuildTime& a, const BuildTime& b) { return a.ms > b.ms; });
  return v;
}

}  // namespace occ
