#pragma once
// The device's attainable multiply-add rate, for `occflow bench ops --filter fma_peak`: a
// kernel of pure arithmetic (shaders/engine/fma_peak.comp) whose rate bounds what any conv kernel
// can reach on the device. Not part of the network.
#include "engine/runtime/recorder.h"
#include "engine/runtime/tensor.h"

namespace occ::ops {

struct FmaPeak {
  static constexpr int kUnroll = 256, kMaxChains = 32;
  // Independent recurrences an invocation (1..kMaxChains). On lavapipe 8 is fastest: fewer
  // leave the multiply + add latency exposed; with more, the multiplies scheduled ahead of
  // their adds need more registers than there are. 256 steps an iteration, so the loop's
  // own cost is small (the measurements: docs/BENCH.md, "conv2d tiles").
  int chains = 8;
  int iterations = 1;  // loop iterations an invocation (kUnroll steps each)
  float a = 0.97f, b = 0.03f, seed_step = 1e-4f;
  // Multiply-adds the dispatch runs for `count` outputs.
  double multiply_adds(int64_t count) const {
    return double(count) * chains * kUnroll * double(iterations);
  }
};

// y[i] = sum over c < chains of the recurrence x <- x * a + b, run kUnroll * iterations
// times from x = (i * chains + c) * seed_step. y is a contiguous tensor; every element is an
// invocation.
void fma_peak(Recorder& rec, const Tensor& y, const FmaPeak& p);

}  // namespace occ::ops
