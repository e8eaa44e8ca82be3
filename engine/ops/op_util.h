#pragma once
// Small helpers shared by the host side of every op.
#include <cstdint>
#include <stdexcept>
#include <string>

#include "engine/context.h"
#include "engine/recorder.h"
#include "engine/tensor.h"

namespace occ::ops {

// How a shader addresses one bound tensor view: element offset, channel and batch strides.
struct ViewPC {
  uint32_t off, cs, ns;
};
inline ViewPC view_pc(const Context& ctx, const Tensor& t) {
  return {bind_offset(ctx, t), uint32_t(t.cstride()), uint32_t(t.nstride())};
}

inline uint32_t groups(uint64_t n, uint32_t local) {
  return uint32_t((n + local - 1) / local);
}

// Throws std::invalid_argument naming the op when cond is false.
inline void require(bool cond, const char* op, const std::string& what) {
  if (!cond) throw std::invalid_argument(std::string(op) + ": " + what);
}

}  // namespace occ::ops
