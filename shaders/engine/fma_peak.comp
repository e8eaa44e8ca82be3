#version 450
#extension GL_GOOGLE_include_directive : require
#extension GL_EXT_control_flow_attributes : require
// The device's attainable multiply-add rate (ops::fma_peak): every invocation runs CHAINS
// independent recurrences acc = acc * a + b, UNROLL steps per loop iteration, and writes
// their sum. No memory traffic inside the loop, so the time is the arithmetic's alone: the
// ceiling a conv kernel's multiply-adds can reach on this device (lavapipe 22.3 splits every
// fma into a multiply and an add). The loop carries CHAINS values; UNROLL steps an
// iteration keep the per-iteration cost (a mask blend a value on lavapipe) to a few percent.
#include "common.glsl"
layout(local_size_x = 64) in;
layout(constant_id = 0) const int CHAINS = 8;  // at most 32 (ops::FmaPeak::kMaxChains)
layout(constant_id = 1) const int UNROLL = 32;
TENSOR_BUFFER_WO(0, Y)
layout(push_constant) uniform PC {
  uint y_off, count, iterations;
  float a, b, seed_step;
} pc;

void main() {
  const uint i = gl_GlobalInvocationID.x;
  if (i >= pc.count) return;
  float acc[32];
  [[unroll]] for (int c = 0; c < CHAINS; ++c) acc[c] = float(i * uint(CHAINS) + uint(c)) * pc.seed_step;
  for (uint it = 0; it < pc.iterations; ++it)
    [[unroll]] for (int u = 0; u < UNROLL; ++u)
      [[unroll]] for (int c = 0; c < CHAINS; ++c) acc[c] = fma(acc[c], pc.a, pc.b);
  float s = 0.0;
  [[unroll]] for (int c = 0; c < CHAINS; ++c) s += acc[c];
  Y[pc.y_off + i] = s;
}
