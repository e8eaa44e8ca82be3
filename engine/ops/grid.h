#pragma once
// A 1-D range of invocations too long for one dispatch dimension (maxComputeWorkGroupCount
// is 65,535 on lavapipe: 16.7M invocations of 256) folded into x and z. The shader
// recovers the linear index as
//   gl_GlobalInvocationID.x + gl_GlobalInvocationID.z * gl_NumWorkGroups.x * gl_WorkGroupSize.x
// and returns past the end. Used by the resize, pool, reduce and copy ops.
#include <algorithm>
#include <cstdint>

namespace occ::ops {

struct FoldedGroups {
  uint32_t x, z;
};
inline FoldedGroups folded_groups(uint64_t n, uint32_t local) {
  uint64_t g = std::max<uint64_t>(1, (n + local - 1) / local);
  uint64_t x = std::min<uint64_t>(g, 65535);
  return {uint32_t(x), uint32_t((g + x - 1) / x)};
}

}  // namespace occ::ops
