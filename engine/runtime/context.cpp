#include "engine/runtime/context.h"

#include <fmt/format.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>

#include "engine/runtime/cache_dir.h"
#include "engine/runtime/error.h"
#include "engine/runtime/kernel.h"
#include "engine/runtime/lavapipe_width.h"

namespace occ {
namespace {

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::tolower(c); });
  return s;
}

const char* type_name(VkPhysicalDeviceType t) {
  switch (t) {
    case VK_PHYSICAL_DEVICE_TYPE_DISCRETE_GPU:
      return "discrete";
    case VK_PHYSICAL_DEVICE_TYPE_INTEGRATED_GPU:
      return "integrated";
    case VK_PHYSICAL_DEVICE_TYPE_VIRTUAL_GPU:
      return "virtual";
    case VK_PHYSICAL_DEVICE_TYPE_CPU:
      return "cpu";
    default:
      return "other";
  }
}

bool layer_available(const char* name) {
  uint32_t n = 0;
  vkEnumerateInstanceLayerProperties(&n, nullptr);
  std::vector<VkLayerProperties> layers(n);
  vkEnumerateInstanceLayerProperties(&n, layers.data());
  for (auto& l : layers)
    if (std::strcmp(l.layerName, name) == 0) return true;
  return false;
}

bool instance_extension_available(const char* name) {
  uint32_t n = 0;
  vkEnumerateInstanceExtensionProperties(nullptr, &n, nullptr);
  std::vector<VkExtensionProperties> ext(n);
  vkEnumerateInstanceExtensionProperties(nullptr, &n, ext.data());
  for (auto& e : ext)
    if (std::strcmp(e.extensionName, name) == 0) return true;
  return false;
}

VKAPI_ATTR VkBool32 VKAPI_CALL on_validation(VkDebugUtilsMessageSeverityFlagBitsEXT severity,
                                             VkDebugUtilsMessageTypeFlagsEXT,
                                             const VkDebugUtilsMessengerCallbackDataEXT* data,
                                             void* user) {
  if (severity >= VK_DEBUG_UTILS_MESSAGE_SEVERITY_WARNING_BIT_EXT) {
    static_cast<Context*>(user)->note_validation_message();
    fmt::print(stderr, "occflow: validation: {}\n", data->pMessage ? data->pMessage : "?");
  }
  return VK_FALSE;
}

VkInstance create_instance(bool validate, bool* debug_utils) {
  prepare_lavapipe_width();  // before the driver loads
  VkApplicationInfo app{};
  app.sType = VK_STRUCTURE_TYPE_APPLICATION_INFO;
  app.pApplicationName = "occflow";
  app.pEngineName = "occflow";
  app.apiVersion = VK_API_VERSION_1_2;
  std::vector<const char*> layers, exts;
  *debug_utils = false;
  if (validate) {
    if (!layer_available("VK_LAYER_KHRONOS_validation"))
      throw std::runtime_error(
          "OCCFLOW_VALIDATE=1 but VK_LAYER_KHRONOS_validation is not installed "
          "(Debian: apt-get install vulkan-validationlayers)");
    layers.push_back("VK_LAYER_KHRONOS_validation");
    if (instance_extension_available(VK_EXT_DEBUG_UTILS_EXTENSION_NAME)) {
      exts.push_back(VK_EXT_DEBUG_UTILS_EXTENSION_NAME);
      *debug_utils = true;
    }
  }
  VkInstanceCreateInfo ci{};
  ci.sType = VK_STRUCTURE_TYPE_INSTANCE_CREATE_INFO;
  ci.pApplicationInfo = &app;
  ci.enabledLayerCount = static_cast<uint32_t>(layers.size());
  ci.ppEnabledLayerNames = layers.data();
  ci.enabledExtensionCount = static_cast<uint32_t>(exts.size());
  ci.ppEnabledExtensionNames = exts.data();
  VkInstance inst = VK_NULL_HANDLE;
  vk_check(vkCreateInstance(&ci, nullptr, &inst), "vkCreateInstance");
  return inst;
}

std::vector<VkPhysicalDevice> physical_devices(VkInstance inst) {
  uint32_t n = 0;
  vk_check(vkEnumeratePhysicalDevices(inst, &n, nullptr), "vkEnumeratePhysicalDevices");
  std::vector<VkPhysicalDevice> devs(n);
  vk_check(vkEnumeratePhysicalDevices(inst, &n, devs.data()), "vkEnumeratePhysicalDevices");
  return devs;
}

DeviceInfo describe(VkPhysicalDevice pd, uint32_t index) {
  VkPhysicalDeviceDriverProperties driver{};
  driver.sType = VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_DRIVER_PROPERTIES;
  VkPhysicalDeviceProperties2 props{};
  props.sType = VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_PROPERTIES_2;
  props.pNext = &driver;
  vkGetPhysicalDeviceProperties2(pd, &props);
  VkPhysicalDeviceMemoryProperties mem{};
  vkGetPhysicalDeviceMemoryProperties(pd, &mem);
  DeviceInfo d;
  d.index = index;
  d.name = props.properties.deviceName;
  d.type = type_name(props.properties.deviceType);
  d.driver = fmt::format("{} {}", driver.driverName, driver.driverInfo);
  d.api_version = props.properties.apiVersion;
  d.max_storage_buffer_range = props.properties.limits.maxStorageBufferRange;
  for (uint32_t i = 0; i < mem.memoryHeapCount; ++i)
    if (mem.memoryHeaps[i].flags & VK_MEMORY_HEAP_DEVICE_LOCAL_BIT)
      d.device_local_bytes += mem.memoryHeaps[i].size;
  return d;
}

int type_rank(const std::string& type) {
  if (type == "discrete") return 0;
  if (type == "integrated") return 1;
  if (type == "virtual") return 2;
  if (type == "cpu") return 3;
  return 4;
}

// Among CPU drivers, lavapipe trains faster than SwiftShader on this project's kernels
// (docs/BENCH.md, "lavapipe and SwiftShader").
int cpu_rank(const DeviceInfo& d) {
  return d.type == "cpu" && lower(d.name).find("llvmpipe") == std::string::npos ? 1 : 0;
}

uint32_t choose_device(const std::vector<DeviceInfo>& infos, const std::string& selector) {
  if (infos.empty())
    throw std::runtime_error(
        "no Vulkan device found (install mesa-vulkan-drivers for lavapipe, the CPU driver)");
  if (!selector.empty()) {
    bool numeric = std::all_of(selector.begin(), selector.end(),
                               [](unsigned char c) { return std::isdigit(c); });
    if (numeric) {
      unsigned long idx = std::stoul(selector);
      if (idx >= infos.size())
        throw std::runtime_error(
            fmt::format("device index {} out of range: {} device(s) found", idx, infos.size()));
      return static_cast<uint32_t>(idx);
    }
    for (const auto& d : infos)
      if (lower(d.name).find(lower(selector)) != std::string::npos) return d.index;
    std::string names;
    for (const auto& d : infos) names += fmt::format("\n  {}: {}", d.index, d.name);
    throw std::runtime_error(
        fmt::format("no Vulkan device matches '{}'; available:{}", selector, names));
  }
  return Context::device_order(infos).front().index;
}

std::string default_cache_path(const VkPhysicalDeviceProperties& p) {
  const std::filesystem::path dir = occflow_cache_dir();
  if (dir.empty()) return {};
  std::string uuid;
  for (uint8_t b : p.pipelineCacheUUID) uuid += fmt::format("{:02x}", b);
  return (dir / fmt::format("pipelines-{:04x}-{:04x}-{}.bin", p.vendorID, p.deviceID, uuid))
      .string();
}

}  // namespace

std::vector<DeviceInfo> Context::list_devices() {
  bool dbg = false;
  VkInstance inst = create_instance(false, &dbg);
  std::vector<DeviceInfo> out;
  try {
    auto devs = physical_devices(inst);
    for (uint32_t i = 0; i < devs.size(); ++i) out.push_back(describe(devs[i], i));
  } catch (...) {
    vkDestroyInstance(inst, nullptr);
    throw;
  }
  vkDestroyInstance(inst, nullptr);
  return out;
}

void Context::clamp_to_minimum_limits(VkPhysicalDeviceLimits& l) {
  l.maxTexelBufferElements = std::min<uint32_t>(l.maxTexelBufferElements, 65536);
  l.maxStorageBufferRange = std::min<uint32_t>(l.maxStorageBufferRange, 1u << 27);
  for (uint32_t& c : l.maxComputeWorkGroupCount) c = std::min<uint32_t>(c, 65535);
  l.maxComputeSharedMemorySize = std::min<uint32_t>(l.maxComputeSharedMemorySize, 16384);
  l.maxPushConstantsSize = std::min<uint32_t>(l.maxPushConstantsSize, 128);
  l.minStorageBufferOffsetAlignment =
      std::max<VkDeviceSize>(l.minStorageBufferOffsetAlignment, 256);
  l.minTexelBufferOffsetAlignment = std::max<VkDeviceSize>(l.minTexelBufferOffsetAlignment, 256);
}

std::vector<RankedDevice> Context::device_order(const std::vector<DeviceInfo>& infos) {
  std::vector<RankedDevice> out;
  for (const auto& d : infos) {
    std::string why = d.type == "discrete"     ? "a discrete GPU"
                      : d.type == "integrated" ? "an integrated GPU"
                      : d.type == "virtual"    ? "a virtual GPU"
                      : d.type == "cpu"
                          ? (cpu_rank(d) == 0 ? "a CPU driver, lavapipe (the faster one here)"
                                              : "a CPU driver, slower than lavapipe here")
                          : "another kind of device";
    out.push_back({d.index, why, type_rank(d.type) * 2 + cpu_rank(d)});
  }
  // Stable: among equals, the driver's enumeration order.
  std::stable_sort(out.begin(), out.end(),
                   [](const RankedDevice& a, const RankedDevice& b) { return a.rank < b.rank; });
  return out;
}

Context::Context(const ContextOptions& opts) {
  bool validate = opts.validate == 1;
  if (opts.validate < 0) {
    const char* v = std::getenv("OCCFLOW_VALIDATE");
    validate = v && *v && std::string(v) != "0";
  }
  bool debug_utils = false;
  instance_ = create_instance(validate, &debug_utils);
  validation_ = validate;
  if (debug_utils) {
    auto create = reinterpret_cast<PFN_vkCreateDebugUtilsMessengerEXT>(
        vkGetInstanceProcAddr(instance_, "vkCreateDebugUtilsMessengerEXT"));
    VkDebugUtilsMessengerCreateInfoEXT ci{};
    ci.sType = VK_STRUCTURE_TYPE_DEBUG_UTILS_MESSENGER_CREATE_INFO_EXT;
    ci.messageSeverity = VK_DEBUG_UTILS_MESSAGE_SEVERITY_WARNING_BIT_EXT |
                         VK_DEBUG_UTILS_MESSAGE_SEVERITY_ERROR_BIT_EXT;
    ci.messageType = VK_DEBUG_UTILS_MESSAGE_TYPE_GENERAL_BIT_EXT |
                     VK_DEBUG_UTILS_MESSAGE_TYPE_VALIDATION_BIT_EXT |
                     VK_DEBUG_UTILS_MESSAGE_TYPE_PERFORMANCE_BIT_EXT;
    ci.pfnUserCallback = on_validation;
    ci.pUserData = this;
    if (create)
      vk_check(create(instance_, &ci, nullptr, &messenger_), "vkCreateDebugUtilsMessengerEXT");
  }

  auto devs = physical_devices(instance_);
  std::vector<DeviceInfo> infos;
  for (uint32_t i = 0; i < devs.size(); ++i) infos.push_back(describe(devs[i], i));
  std::string selector = opts.device;
  if (selector.empty())
    if (const char* e = std::getenv("OCCFLOW_DEVICE"); e) selector = e;
  uint32_t idx = choose_device(infos, selector);
  physical_ = devs[idx];
  info_ = infos[idx];

  VkPhysicalDeviceProperties props{};
  vkGetPhysicalDeviceProperties(physical_, &props);
  limits_ = props.limits;
  min_limits_ = opts.min_limits == 1;
  if (opts.min_limits < 0) {
    const char* e = std::getenv("OCCFLOW_MIN_LIMITS");
    min_limits_ = e && *e && std::string(e) != "0";
  }
  if (min_limits_) clamp_to_minimum_limits(limits_);
  timestamp_period_ns_ = props.limits.timestampPeriod;
  vkGetPhysicalDeviceMemoryProperties(physical_, &mem_props_);
  for (uint32_t i = 0; i < mem_props_.memoryTypeCount; ++i) {
    auto f = mem_props_.memoryTypes[i].propertyFlags;
    const auto want = VK_MEMORY_PROPERTY_DEVICE_LOCAL_BIT | VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT |
                      VK_MEMORY_PROPERTY_HOST_COHERENT_BIT;
    if ((f & want) == want && (is_cpu() || info_.type == "integrated")) unified_memory_ = true;
  }
  bool staging = opts.force_staging == 1;
  if (opts.force_staging < 0) {
    const char* e = std::getenv("OCCFLOW_FORCE_STAGING");
    staging = e && *e && std::string(e) != "0";
  }
  if (staging) unified_memory_ = false;

  uint32_t nq = 0;
  vkGetPhysicalDeviceQueueFamilyProperties(physical_, &nq, nullptr);
  std::vector<VkQueueFamilyProperties> qf(nq);
  vkGetPhysicalDeviceQueueFamilyProperties(physical_, &nq, qf.data());
  bool found = false;
  for (uint32_t i = 0; i < nq && !found; ++i)
    if (qf[i].queueFlags & VK_QUEUE_COMPUTE_BIT) {
      queue_family_ = i;
      found = true;
      timestamps_ = qf[i].timestampValidBits > 0 && props.limits.timestampPeriod > 0;
    }
  if (!found) throw std::runtime_error(fmt::format("device '{}' has no compute queue", info_.name));

  float prio = 1.0f;
  VkDeviceQueueCreateInfo qci{};
  qci.sType = VK_STRUCTURE_TYPE_DEVICE_QUEUE_CREATE_INFO;
  qci.queueFamilyIndex = queue_family_;
  qci.queueCount = 1;
  qci.pQueuePriorities = &prio;
  // Optional features kernels may use when present (conv2d reads 32 bytes a load as
  // u64vec4 where shaderInt64 exists).
  VkPhysicalDeviceFeatures supported{}, enabled{};
  vkGetPhysicalDeviceFeatures(physical_, &supported);
  enabled.shaderInt64 = supported.shaderInt64;
  shader_int64_ = supported.shaderInt64 == VK_TRUE;
  VkDeviceCreateInfo dci{};
  dci.sType = VK_STRUCTURE_TYPE_DEVICE_CREATE_INFO;
  dci.queueCreateInfoCount = 1;
  dci.pQueueCreateInfos = &qci;
  dci.pEnabledFeatures = &enabled;
  vk_check(vkCreateDevice(physical_, &dci, nullptr, &device_), "vkCreateDevice");
  vkGetDeviceQueue(device_, queue_family_, 0, &queue_);

  VkCommandPoolCreateInfo pci{};

  pci.sType = VK_STRUCTURE_TYPE_COMMAND_POOL_CREATE_INFO;
  pci.flags = VK_COMMAND_POOL_CREATE_RESET_COMMAND_BUFFER_BIT;
  pci.queueFamilyIndex = queue_family_;
  vk_check(vkCreateCommandPool(device_, &pci, nullptr, &command_pool_), "vkCreateCommandPool");
  VkFenceCreateInfo fci{};
  fci.sType = VK_STRUCTURE_TYPE_FENCE_CREATE_INFO;
  vk_check(vkCreateFence(device_, &fci, nullptr, &fence_), "vkCreateFence");

  // Pipeline cache on disk: a header that does not match this device is simply not used.
  pipeline_cache_path_ = opts.pipeline_cache == "-"    ? std::string()
                         : opts.pipeline_cache.empty() ? default_cache_path(props)
                                                       : opts.pipeline_cache;
  std::vector<char> blob;
  if (!pipeline_cache_path_.empty()) {
    std::ifstream f(pipeline_cache_path_, std::ios::binary);
    if (f) blob.assign(std::istreambuf_iterator<char>(f), {});
    if (blob.size() >= 16 + VK_UUID_SIZE &&
        std::memcmp(blob.data() + 16, props.pipelineCacheUUID, VK_UUID_SIZE) != 0)
      blob.clear();
  }
  VkPipelineCacheCreateInfo cci{};
  cci.sType = VK_STRUCTURE_TYPE_PIPELINE_CACHE_CREATE_INFO;
  cci.initialDataSize = blob.size();
  cci.pInitialData = blob.empty() ? nullptr : blob.data();
  if (vkCreatePipelineCache(device_, &cci, nullptr, &pipeline_cache_) != VK_SUCCESS) {
    cci.initialDataSize = 0;
    cci.pInitialData = nullptr;
    vk_check(vkCreatePipelineCache(device_, &cci, nullptr, &pipeline_cache_),
             "vkCreatePipelineCache");
  }
  kernels_ = std::make_unique<KernelCache>(device_, pipeline_cache_);
  if (!opts.quiet && std::getenv("OCCFLOW_QUIET") == nullptr)
    fmt::print(stderr, "occflow: device {} ({}){}{}\n", info_.name, info_.type,
               validation_ ? ", validation on" : "", min_limits_ ? ", minimum limits" : "");
}

size_t Context::pipelines() const {
  return kernels_->size();
}

Context::~Context() {
  if (device_) vkDeviceWaitIdle(device_);
  kernels_.reset();
  if (pipeline_cache_) {
    try {
      save_pipeline_cache();
    } catch (...) {
    }
    vkDestroyPipelineCache(device_, pipeline_cache_, nullptr);
  }
  if (fence_) vkDestroyFence(device_, fence_, nullptr);
  if (command_pool_) vkDestroyCommandPool(device_, command_pool_, nullptr);
  if (device_) vkDestroyDevice(device_, nullptr);
  if (messenger_) {
    auto destroy = reinterpret_cast<PFN_vkDestroyDebugUtilsMessengerEXT>(
        vkGetInstanceProcAddr(instance_, "vkDestroyDebugUtilsMessengerEXT"));
    if (destroy) destroy(instance_, messenger_, nullptr);
  }
  if (instance_) vkDestroyInstance(instance_, nullptr);
}

void Context::save_pipeline_cache() {
  if (pipeline_cache_path_.empty()) return;
  size_t size = 0;
  if (vkGetPipelineCacheData(device_, pipeline_cache_, &size, nullptr) != VK_SUCCESS || size == 0)
    return;
  std::vector<char> data(size);
  if (vkGetPipelineCacheData(device_, pipeline_cache_, &size, data.data()) != VK_SUCCESS) return;
  namespace fs = std::filesystem;
  std::error_code ec;
  fs::create_directories(fs::path(pipeline_cache_path_).parent_path(), ec);
  std::string tmp = pipeline_cache_path_ + ".tmp" + std::to_string(::getpid());
  {
    std::ofstream f(tmp, std::ios::binary);
    if (!f) return;
    f.write(data.data(), static_cast<std::streamsize>(size));
    if (!f) return;
  }
  fs::rename(tmp, pipeline_cache_path_, ec);
  if (ec) fs::remove(tmp, ec);
}

uint32_t Context::find_memory_type(uint32_t bits, VkMemoryPropertyFlags want,
                                   VkMemoryPropertyFlags avoid) const {
  for (uint32_t i = 0; i < mem_props_.memoryTypeCount; ++i) {
    auto f = mem_props_.memoryTypes[i].propertyFlags;
    if ((bits & (1u << i)) && (f & want) == want && (f & avoid) == 0) return i;
  }
  for (uint32_t i = 0; i < mem_props_.memoryTypeCount; ++i) {
    auto f = mem_props_.memoryTypes[i].propertyFlags;
    if ((bits & (1u << i)) && (f & want) == want) return i;
  }
  return UINT32_MAX;
}

VkCommandBuffer Context::begin_one_shot() {
  VkCommandBufferAllocateInfo ai{};
  ai.sType = VK_STRUCTURE_TYPE_COMMAND_BUFFER_ALLOCATE_INFO;
  ai.commandPool = command_pool_;
  ai.level = VK_COMMAND_BUFFER_LEVEL_PRIMARY;
  ai.commandBufferCount = 1;
  VkCommandBuffer cb = VK_NULL_HANDLE;
  vk_check(vkAllocateCommandBuffers(device_, &ai, &cb), "vkAllocateCommandBuffers");
  VkCommandBufferBeginInfo bi{};
  bi.sType = VK_STRUCTURE_TYPE_COMMAND_BUFFER_BEGIN_INFO;
  bi.flags = VK_COMMAND_BUFFER_USAGE_ONE_TIME_SUBMIT_BIT;
  vk_check(vkBeginCommandBuffer(cb, &bi), "vkBeginCommandBuffer");
  return cb;
}

void Context::end_one_shot(VkCommandBuffer cb) {
  vk_check(vkEndCommandBuffer(cb), "vkEndCommandBuffer");
  try {
    submit_and_wait({cb});
  } catch (...) {
    vkFreeCommandBuffers(device_, command_pool_, 1, &cb);
    throw;
  }
  vkFreeCommandBuffers(device_, command_pool_, 1, &cb);
}

void Context::submit_and_wait(const std::vector<VkCommandBuffer>& cbs) {
  std::lock_guard<std::mutex> lock(queue_mutex_);
  VkSubmitInfo si{};
  si.sType = VK_STRUCTURE_TYPE_SUBMIT_INFO;
  si.commandBufferCount = static_cast<uint32_t>(cbs.size());
  si.pCommandBuffers = cbs.data();
  vk_check(vkResetFences(device_, 1, &fence_), "vkResetFences");
  vk_check(vkQueueSubmit(queue_, 1, &si, fence_), "vkQueueSubmit");
  vk_check(vkWaitForFences(device_, 1, &fence_, VK_TRUE, UINT64_MAX), "vkWaitForFences");
}

}  // namespace occ
