#version 450
#extension GL_GOOGLE_include_directive : require
// Masked psi-mean, backward: one invocation per element (n, c, p).
//   dL/dA(n,c,p) = gL * w(p) / (norm[dir] * C) * psi'(A - B),  dL/dB = -dL/dA
// norm[dir] = sum of the weights of direction dir + 1e-6 (saved by loss_finalize.comp).
// No gradient into the masks. Flags: bit0 write GA, bit1 write GB, bit2/3 accumulate into
// GA/GB, bits 4..6 the weight flags of loss_common.glsl (shifted by 4).
#include "common.glsl"
#include "loss_common.glsl"
layout(local_size_x = 256) in;
// Inputs as R32F uniform texel buffers: on lavapipe a texel fetch is a vector gather, a
// storage-buffer load a per-lane loop.
TEXELS(0, A)
TEXELS(1, B)
TEXELS(2, WA)
TEXELS(3, WB)
TEXELS(4, NORM)
TEXELS(5, GLOSS)
TENSOR_BUFFER(6, GA)
TENSOR_BUFFER(7, GB)
layout(push_constant) uniform PC {
  uint a_off, a_cs, a_ns, b_off, b_cs, b_ns;
  uint wa_off, wa_ns, wb_off, wb_ns;
  uint norm_off, gloss_off;
  uint ga_off, ga_cs, ga_ns, gb_off, gb_cs, gb_ns;
  uint half_n, c, hw, flags;
} pc;
void main() {
  uint i = gl_GlobalInvocationID.x;
  uint per_n = pc.c * pc.hw;
  if (i >= 2u * pc.half_n * per_n) return;
  uint n = i / per_n, r = i - n * per_n, c = r / pc.hw, p = r - c * pc.hw;
  uint dir = n / pc.half_n;
  uint wf = pc.flags >> 4;
  float w = 1.0;
  if ((wf & LOSS_HAS_WA) != 0u) {
    float m = FETCH1(WA, pc.wa_off + n * pc.wa_ns + p);
    w = (wf & LOSS_COMPLEMENT_WA) != 0u ? 1.0 - m : m;
  }
  if ((wf & LOSS_HAS_WB) != 0u) w *= FETCH1(WB, pc.wb_off + n * pc.wb_ns + p);
  float s =
      FETCH1(GLOSS, pc.gloss_off) * w / (FETCH1(NORM, pc.norm_off + dir) * float(pc.c));
  float d = FETCH1(A, pc.a_off + n * pc.a_ns + c * pc.a_cs + p) -
            FETCH1(B, pc.b_off + n * pc.b_ns + c * pc.b_cs + p);
  float ga = s * loss_psi_grad(d);
  if ((pc.flags & 1u) != 0u) {
    uint o = pc.ga_off + n * pc.ga_ns + c * pc.ga_cs + p;
    GA[o] = (pc.flags & 4u) != 0u ? GA[o] + ga : ga;
  }
  if ((pc.flags & 2u) != 0u) {
    uint o = pc.gb_off + n * pc.gb_ns + c * pc.gb_cs + p;
    GB[o] = (pc.flags & 8u) != 0u ? GB[o] - ga : -ga;
  }
}
