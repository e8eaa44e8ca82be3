#pragma once
// A VkBuffer with its own memory. Device buffers are device-local (and mapped too where
// the device has unified memory, as lavapipe does); host buffers are mapped staging memory.
#include <vulkan/vulkan.h>

#include <cstdint>
#include <string>

namespace occ {

class Context;

enum class MemoryKind { Device, Host };

class Buffer {
 public:
  Buffer(Context& ctx, VkDeviceSize bytes, MemoryKind kind, const std::string& label = "buffer");
  ~Buffer();
  Buffer(const Buffer&) = delete;
  Buffer& operator=(const Buffer&) = delete;

  VkBuffer handle() const { return buffer_; }
  VkDeviceSize size() const { return size_; }
  // Host pointer when the memory is mapped, else nullptr.
  void* mapped() const { return mapped_; }
  MemoryKind kind() const { return kind_; }
  const std::string& label() const { return label_; }
  uint64_t id() const { return id_; }

 private:
  Context& ctx_;
  VkBuffer buffer_ = VK_NULL_HANDLE;
  VkDeviceMemory memory_ = VK_NULL_HANDLE;
  VkDeviceSize size_ = 0;
  void* mapped_ = nullptr;
  MemoryKind kind_;
  std::string label_;
  uint64_t id_;
};

}  // namespace occ
