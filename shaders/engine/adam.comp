#version 450
#extension GL_GOOGLE_include_directive : require
// Adam with decoupled weight decay, over the whole parameter buffer in one dispatch,
// in PyTorch's AdamW order. Hyperparameters come from a host-written control block (the
// command buffer is recorded once); the update is skipped when the control block disables
// it (lr = 0) or when the gradient statistics flagged a non-finite gradient.
// An invocation updates 4 consecutive elements (the host keeps the element count a
// multiple of 4), each by the same scalar operations in the same order as one at a time:
// its reads are RGBA32F texels and its writes one vec4 store an array (on lavapipe a
// texel fetch is a vector gather, a storage access a per-lane loop, so 4 elements a
// loop instead of 1 and 2 fetches of the control block instead of 8 loads). vec4, not
// 64-bit words: devices without shaderInt64 (SwiftShader) run it too.
#include "common.glsl"
layout(local_size_x = 64) in;
// The updated parameters and moments (bindings 0-2) are read through texel views of the
// same bytes (3-5): each invocation reads its own elements before it writes them.
layout(std430, set = 0, binding = 0) writeonly buffer P_buf { vec4 P4[]; };
layout(std430, set = 0, binding = 1) writeonly buffer M_buf { vec4 M4[]; };
layout(std430, set = 0, binding = 2) writeonly buffer V_buf { vec4 V4[]; };
TEXELS(3, Pr)
TEXELS(4, Mr)
TEXELS(5, Vr)
TEXELS(6, G)
TEXELS(7, S)  // R32F: GradStats::stats(), [1] = all finite
TEXELS(8, C)  // lr, beta1, beta2, eps | wd, step_size = lr / bc1, sqrt(bc2), enabled
layout(push_constant) uniform PC {
  uint n4;    // elements / 4
  uint s_off;  // the stats' element offset in their binding
} pc;

void main() {
  const uint i = gl_GlobalInvocationID.x;
  const vec4 c0 = FETCH4(C, 0u), c1 = FETCH4(C, 1u);
  if (i >= pc.n4 || c1.w == 0.0 || FETCH1(S, pc.s_off + 1u) == 0.0) return;
  const float lr = c0.x, b1 = c0.y, b2 = c0.z, eps = c0.w, wd = c1.x;
  const vec4 g = FETCH4(G, i);
  const vec4 p = FETCH4(Pr, i) * (1.0 - lr * wd);
  const vec4 m = b1 * FETCH4(Mr, i) + (1.0 - b1) * g;
  const vec4 v = b2 * FETCH4(Vr, i) + (1.0 - b2) * g * g;
  M4[i] = m;
  V4[i] = v;
  P4[i] = p - c1.y * (m / (sqrt(v) / c1.z + eps));
}
