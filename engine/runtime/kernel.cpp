#include "engine/runtime/kernel.h"

#include <fmt/format.h>

#include <stdexcept>

#include "engine/runtime/error.h"
#include "engine/runtime/shader_set.h"

namespace occ {

KernelCache::KernelCache(VkDevice device, VkPipelineCache pipeline_cache)
    : device_(device), pipeline_cache_(pipeline_cache) {}

KernelCache::~KernelCache() {
  VkDevice d = device_;
  for (auto& [key, k] : kernels_) {
    vkDestroyPipeline(d, k->pipeline, nullptr);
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

  std::vector<VkSpecializationMapEntry> entries(spec.size());
  for (uint32_t i = 0; i < spec.size(); ++i) entries[i] = {i, i * 4, 4};
  VkSpecializationInfo si{static_cast<uint32_t>(entries.size()), entries.data(), spec.size() * 4,
                          spec.data()};
  VkComputePipelineCreateInfo ci{};
  ci.sType = VK_STRUCTURE_TYPE_COMPUTE_PIPELINE_CREATE_INFO;
  ci.stage.sType = VK_STRUCTURE_TYPE_PIPELINE_SHADER_STAGE_CREATE_INFO;
  ci.stage.stage = VK_SHADER_STAGE_COMPUTE_BIT;
  ci.stage.module = module;
  ci.stage.pName = "main";
  ci.stage.pSpecializationInfo = spec.empty() ? nullptr : &si;
  ci.layout = k->layout;
  VkResult r = vkCreateComputePipelines(d, pipeline_cache_, 1, &ci, nullptr, &k->pipeline);
  if (r != VK_SUCCESS) {
    vkDestroyPipelineLayout(d, k->layout, nullptr);
    vkDestroyDescriptorSetLayout(d, k->set_layout, nullptr);
    throw VulkanError(r, fmt::format("creating the pipeline for shader '{}'", shader.name));
  }
  const Kernel& ref = *k;
  kernels_.emplace(std::move(key), std::move(k));
  return ref;
}

}  // namespace occ
