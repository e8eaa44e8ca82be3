#pragma once
// Small helpers shared by the host side of every op.
#include <algorithm>
#include <cstdint>
#include <initializer_list>
#include <stdexcept>
#include <string>

#include "engine/runtime/context.h"
#include "engine/runtime/recorder.h"
#include "engine/runtime/shader_set.h"
#include "engine/runtime/tensor.h"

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

// How many of `count` items spaced `stride` elements apart, the first spanning `one` bytes,
// fit one binding of `limit` bytes; at least 1.
inline int items_fitting(uint64_t limit, uint64_t one, int64_t stride, int count) {
  const uint64_t step = 4ull * uint64_t(stride);
  if (count <= 1 || one >= limit || step == 0) return 1;
  return int(std::min<uint64_t>(uint64_t(count), (limit - one) / step + 1));
}
// Samples / channels of t (from the first) whose binding fits binding_limit; at least 1.
inline int samples_fitting(const Context& ctx, const Tensor& t) {
  return items_fitting(binding_limit(ctx), t.batch(0, 1).byte_extent(), t.nstride(), t.n());
}
inline int channels_fitting(const Context& ctx, const Tensor& t) {
  return items_fitting(binding_limit(ctx), t.channels(0, 1).byte_extent(), t.cstride(), t.c());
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

inline int64_t ceil_div(int64_t a, int64_t b) {
  return (a + b - 1) / b;
}

// Elements [off, off + count) of a contiguous scratch tensor as a view (the reductions'
// partial sums).
inline Tensor scratch_slice(const Tensor& scratch, int64_t off, int64_t count) {
  return scratch.reshaped(Shape{1, int(scratch.numel()), 1, 1}).channels(int(off), int(count));
}

// Throws std::invalid_argument naming the op when cond is false.
inline void require(bool cond, const char* op, const std::string& what) {
  if (!cond) throw std::invalid_argument(std::string(op) + ": " + what);
}

}  // namespace occ::ops
