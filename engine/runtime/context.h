#pragma once
// The Vulkan context: one headless instance, one device, one compute queue per process.
// Device choice: ContextOptions::device, else $OCCFLOW_DEVICE (an index or a substring of
// the name), else Context::device_order's first: a discrete GPU, then integrated, then
// virtual, then a CPU driver (lavapipe before SwiftShader: faster here), then the rest.
#include <vulkan/vulkan.h>

#include <atomic>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <typeindex>
#include <vector>

namespace occ {

class KernelCache;

struct DeviceInfo {
  uint32_t index = 0;
  std::string name;
  std::string type;  // "discrete", "integrated", "virtual", "cpu", "other"
  std::string driver;
  uint32_t api_version = 0;
  uint64_t max_storage_buffer_range = 0;
  uint64_t device_local_bytes = 0;
};

// A device's place in the default order, and why.
struct RankedDevice {
  uint32_t index = 0;
  std::string why;
  int rank = 0;  // lower first
};

struct ContextOptions {
  std::string device;          // empty: $OCCFLOW_DEVICE, then the default rule
  int validate = -1;           // -1: $OCCFLOW_VALIDATE; 0 off; 1 on
  bool quiet = false;          // no "using device" line
  std::string pipeline_cache;  // file; empty: default location, "-": none
  // -1: $OCCFLOW_MIN_LIMITS; 1: see the device's limits clamped to the Vulkan minimums
  // (Context::clamp_to_minimum_limits), so a run on lavapipe takes the paths a minimal
  // device takes; 0: the device's own.
  int min_limits = -1;
  // -1: $OCCFLOW_FORCE_STAGING; 1: treat device memory as a discrete GPU's (not mapped:
  // uploads, downloads and fills go through staging buffers and copies), the path a
  // discrete GPU takes, on any device; 0: unified memory where the device has it.
  int force_staging = -1;
};

class Context {
 public:
  explicit Context(const ContextOptions& opts = {});
  ~Context();
  Context(const Context&) = delete;
  Context& operator=(const Context&) = delete;

  static std::vector<DeviceInfo> list_devices();
  // The default order of `infos` (the first is chosen when nothing names a device).
  static std::vector<RankedDevice> device_order(const std::vector<DeviceInfo>& infos);

  VkInstance instance() const { return instance_; }
  VkPhysicalDevice physical() const { return physical_; }
  VkDevice device() const { return device_; }
  VkQueue queue() const { return queue_; }
  uint32_t queue_family() const { return queue_family_; }
  const DeviceInfo& info() const { return info_; }
  // The device's limits (clamped to the Vulkan minimums when min_limits is on).
  const VkPhysicalDeviceLimits& limits() const { return limits_; }
  bool min_limits() const { return min_limits_; }
  // The limits the engine relies on, at most their Vulkan 1.2 minimum (alignments at least
  // the largest value the spec allows): maxTexelBufferElements 65,536,
  // maxStorageBufferRange 2^27, maxComputeWorkGroupCount 65,535 a dimension,
  // maxComputeSharedMemorySize 16,384, maxPushConstantsSize 128, storage and texel offset
  // alignments 256.
  static void clamp_to_minimum_limits(VkPhysicalDeviceLimits& l);
  bool is_cpu() const { return info_.type == "cpu"; }
  // Device-local memory is also host-visible (lavapipe, integrated GPUs, ReBAR): no staging.
  bool unified_memory() const { return unified_memory_; }
  double timestamp_period_ns() const { return timestamp_period_ns_; }
  bool timestamps_supported() const { return timestamps_; }
  // shaderInt64 is enabled (64-bit integer types in shaders).
  bool shader_int64() const { return shader_int64_; }
  VkPipelineCache pipeline_cache() const { return pipeline_cache_; }
  KernelCache& kernels() { return *kernels_; }
  size_t pipelines() const;  // distinct compute pipelines made so far
  VkCommandPool command_pool() const { return command_pool_; }

  // The tuning of one op family, chosen once per context: made by T::for_device(*this) at
  // its first use (e.g. ops::Conv2dTuning), replaced by set_op_settings (a bench flag, a
  // test). The op functions take it as an argument; this only keeps the context's choice.
  template <class T>
  const T& op_settings() {
    std::lock_guard<std::mutex> lock(op_settings_mutex_);
    auto& slot = op_settings_[std::type_index(typeid(T))];
    if (!slot) slot = std::make_shared<T>(T::for_device(*this));
    return *static_cast<const T*>(slot.get());
  }
  template <class T>
  void set_op_settings(const T& value) {
    std::lock_guard<std::mutex> lock(op_settings_mutex_);
    op_settings_[std::type_index(typeid(T))] = std::make_shared<T>(value);
  }

  uint32_t find_memory_type(uint32_t type_bits, VkMemoryPropertyFlags want,
                            VkMemoryPropertyFlags avoid = 0) const;

  // Validation layer messages seen so far (errors and warnings); 0 when validation is off.
  bool validation_enabled() const { return validation_; }
  uint64_t validation_messages() const { return validation_count_.load(); }
  void note_validation_message() { ++validation_count_; }

  // A one-shot command buffer, submitted and waited for (transfers, resets).
  VkCommandBuffer begin_one_shot();
  void end_one_shot(VkCommandBuffer cb);
  void submit_and_wait(const std::vector<VkCommandBuffer>& cbs);

  std::mutex& queue_mutex() { return queue_mutex_; }

 private:
  void save_pipeline_cache();

  VkInstance instance_ = VK_NULL_HANDLE;
  VkDebugUtilsMessengerEXT messenger_ = VK_NULL_HANDLE;
  VkPhysicalDevice physical_ = VK_NULL_HANDLE;
  VkDevice device_ = VK_NULL_HANDLE;
  VkQueue queue_ = VK_NULL_HANDLE;
  uint32_t queue_family_ = 0;
  VkCommandPool command_pool_ = VK_NULL_HANDLE;
  VkFence fence_ = VK_NULL_HANDLE;
  VkPipelineCache pipeline_cache_ = VK_NULL_HANDLE;
  std::string pipeline_cache_path_;
  VkPhysicalDeviceMemoryProperties mem_props_{};
  VkPhysicalDeviceLimits limits_{};
  DeviceInfo info_;
  bool unified_memory_ = false;
  bool timestamps_ = false;
  bool shader_int64_ = false;
  bool min_limits_ = false;
  double timestamp_period_ns_ = 1.0;
  bool validation_ = false;
  std::atomic<uint64_t> validation_count_{0};
  std::unique_ptr<KernelCache> kernels_;
  std::map<std::type_index, std::shared_ptr<void>> op_settings_;
  std::mutex op_settings_mutex_;
  std::mutex queue_mutex_;
};

}  // namespace occ
