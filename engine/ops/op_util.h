#pragma once
// Small helpers shared by the host side of every op.
#include <algorithm>
#include <cstdint>
#include <initializer_list>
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

// The largest storage binding ops plan for: maxStorageBufferRange less room for alignment,
// or a smaller figure set by tests (set_binding_limit_for_tests) to exercise slicing on
// small shapes. Returns the previous override (0: none).
uint64_t binding_limit(const Context& ctx);
uint64_t set_binding_limit_for_tests(uint64_t bytes);

// Samples of t (from the first) whose binding fits binding_limit; at least 1.
inline int samples_fitting(const Context& ctx, const Tensor& t) {
  const uint64_t limit = binding_limit(ctx);
  const uint64_t one = t.batch(0, 1).byte_extent(), ns = 4ull * uint64_t(t.nstride());
  if (t.n() <= 1 || one >= limit || ns == 0) return 1;
  return int(std::min<uint64_t>(uint64_t(t.n()), (limit - one) / ns + 1));
}

// Channels of t (from the first) whose binding fits binding_limit; at least 1.
inline int channels_fitting(const Context& ctx, const Tensor& t) {
  const uint64_t limit = binding_limit(ctx);
  const uint64_t one = t.channels(0, 1).byte_extent(), cs = 4ull * uint64_t(t.cstride());
  if (t.c() <= 1 || one >= limit || cs == 0) return 1;
  return int(std::min<uint64_t>(uint64_t(t.c()), (limit - one) / cs + 1));
}

// Calls fn(n0, count) over slices of an n-sample batch such that each tensor's slice binds
// within maxStorageBufferRange (a wide concat tensor at full resolution can exceed it with
// two samples). Ops whose samples are independent launch per slice through this.
template <class F>
void over_batch_slices(const Context& ctx, std::initializer_list<Tensor> ts, int n, F fn) {
  int step = n;
  for (const Tensor& t : ts)
    if (t.defined()) step = std::min(step, samples_fitting(ctx, t));
  for (int n0 = 0; n0 < n; n0 += std::max(step, 1)) fn(n0, std::min(std::max(step, 1), n - n0));
}

// Throws std::invalid_argument naming the op when cond is false.
inline void require(bool cond, const char* op, const std::string& what) {
  if (!cond) throw std::invalid_argument(std::string(op) + ": " + what);
}

}  // namespace occ::ops
