#version 450
#extension GL_GOOGLE_include_directive : require
// Last pass of the warp's gradient by X: dX (+)= fixed-point accumulator * 2^-e, per
// element (see warp_common.glsl). A plane whose dY held a NaN or Inf gets NaN, so a
// non-finite gradient is never silently turned into a finite one.
#include "common.glsl"
#include "warp_common.glsl"
layout(local_size_x = 256) in;
layout(std430, set = 0, binding = 0) readonly buffer acc_buf { uint ACC[]; };
TENSOR_BUFFER(1, DX)
layout(push_constant) uniform PC {
  uint acc_off, dx_off, dx_cs, dx_ns, n, c, xhw;
  int log2_hw;
  uint accumulate;
} pc;

void main() {
  const uint i = gl_GlobalInvocationID.x;
  const uint planes = pc.n * pc.c;
  if (i >= planes * pc.xhw) return;
  const uint plane = i / pc.xhw, q = i - plane * pc.xhw;
  const uint n = plane / pc.c, c = plane - n * pc.c;
  const uint mbits = ACC[pc.acc_off + plane];
  float v;
  if (mbits >= 0x7f800000u) {
    v = uintBitsToFloat(0x7fc00000u);
  } else {
    const uint a = pc.acc_off + planes + 2u * i;
    v = warp_scale(warp_fixed_to_float(ACC[a], ACC[a + 1u]),
                   -warp_fixed_exponent(mbits, pc.log2_hw));
  }
  const uint o = pc.dx_off + n * pc.dx_ns + c * pc.dx_cs + q;
  DX[o] = pc.accumulate != 0u ? DX[o] + v : v;
}
