#pragma once
// Errors from the engine: every failing Vulkan call becomes an exception that names the
// call and the result, with a plain-words hint for the results users actually meet.
#include <vulkan/vulkan.h>

#include <stdexcept>
#include <string>

namespace occ {

class VulkanError : public std::runtime_error {
 public:
  VulkanError(VkResult result, const std::string& what);
  VkResult result() const { return result_; }

 private:
  VkResult result_;
};

const char* vk_result_name(VkResult r);
// Throws VulkanError when r is not VK_SUCCESS (VK_INCOMPLETE and friends count as success).
void vk_check(VkResult r, const char* what);

}  // namespace occ
