#pragma once
// The host CPU a benchmark ran on. On a CPU Vulkan driver the step time depends on the
// host's vector units as much as on the engine (and PyTorch's on its own kernels), so
// every bench report names the CPU beside the device.
#include <string>

namespace occ::tools {

// "<model name> (<n> cores, <widest vector ISA>)" from /proc/cpuinfo, or "unknown".
std::string host_cpu();

}  // namespace occ::tools
