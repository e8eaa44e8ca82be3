#include "engine/runtime/buffer.h"

#include <fmt/format.h>

#include <atomic>

#include "engine/runtime/context.h"
#include "engine/runtime/error.h"

namespace occ {

static std::atomic<uint64_t> g_next_id{1};

Buffer::Buffer(Context& ctx, VkDeviceSize bytes, MemoryKind kind, const std::string& label)
    : ctx_(ctx), size_(bytes), kind_(kind), label_(label), id_(g_next_id++) {
  if (bytes == 0) size_ = bytes = 4;
  VkBufferCreateInfo bi{};
  bi.sType = VK_STRUCTURE_TYPE_BUFFER_CREATE_INFO;
  bi.size = bytes;
  bi.usage = VK_BUFFER_USAGE_STORAGE_BUFFER_BIT | VK_BUFFER_USAGE_UNIFORM_TEXEL_BUFFER_BIT |
             VK_BUFFER_USAGE_TRANSFER_SRC_BIT | VK_BUFFER_USAGE_TRANSFER_DST_BIT;
  bi.sharingMode = VK_SHARING_MODE_EXCLUSIVE;
  vk_check(vkCreateBuffer(ctx.device(), &bi, nullptr, &buffer_), "vkCreateBuffer");
  VkMemoryRequirements req{};
  vkGetBufferMemoryRequirements(ctx.device(), buffer_, &req);

  const VkMemoryPropertyFlags host =
      VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT | VK_MEMORY_PROPERTY_HOST_COHERENT_BIT;
  uint32_t type = UINT32_MAX;
  bool map = false;
  if (kind == MemoryKind::Host) {
    type = ctx.find_memory_type(req.memoryTypeBits, host | VK_MEMORY_PROPERTY_HOST_CACHED_BIT);
    if (type == UINT32_MAX) type = ctx.find_memory_type(req.memoryTypeBits, host);
    map = true;
  } else if (ctx.unified_memory()) {
    type = ctx.find_memory_type(req.memoryTypeBits, VK_MEMORY_PROPERTY_DEVICE_LOCAL_BIT | host);
    map = true;
  } else {
    type = ctx.find_memory_type(req.memoryTypeBits, VK_MEMORY_PROPERTY_DEVICE_LOCAL_BIT,
                                VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT);
  }
  if (type == UINT32_MAX) {
    vkDestroyBuffer(ctx.device(), buffer_, nullptr);
    throw std::runtime_error(
        fmt::format("no suitable memory type for {} ({} bytes)", label, bytes));
  }
  VkMemoryAllocateInfo ai{};
  ai.sType = VK_STRUCTURE_TYPE_MEMORY_ALLOCATE_INFO;
  ai.allocationSize = req.size;
  ai.memoryTypeIndex = type;
  VkResult r = vkAllocateMemory(ctx.device(), &ai, nullptr, &memory_);
  if (r != VK_SUCCESS) {
    vkDestroyBuffer(ctx.device(), buffer_, nullptr);
    throw VulkanError(r, fmt::format("allocating {:.1f} MiB for {}", req.size / 1048576.0, label));
  }
  vk_check(vkBindBufferMemory(ctx.device(), buffer_, memory_, 0), "vkBindBufferMemory");
  if (map)
    vk_check(vkMapMemory(ctx.device(), memory_, 0, VK_WHOLE_SIZE, 0, &mapped_), "vkMapMemory");
}

Buffer::~Buffer() {
  if (mapped_) vkUnmapMemory(ctx_.device(), memory_);
  if (buffer_) vkDestroyBuffer(ctx_.device(), buffer_, nullptr);
  if (memory_) vkFreeMemory(ctx_.device(), memory_, nullptr);
}

}  // namespace occ
