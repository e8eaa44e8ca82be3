#version 450
#extension GL_GOOGLE_include_directive : require
// Pass 2: S[0] = sum of the partial sums of squares, S[1] = 1 if it is finite, else 0
// (any NaN or Inf gradient makes it non-finite). One workgroup; each invocation loops over
// parts / 256 partials, far under the loop limit for any parameter count.
#include "common.glsl"
layout(local_size_x = 256) in;
TENSOR_BUFFER_RO(0, P)
TENSOR_BUFFER_WO(1, S)
layout(push_constant) uniform PC { uint parts; } pc;
shared float part[256];
void main() {
  uint l = gl_LocalInvocationID.x;
  float s = 0.0;
  for (uint i = l; i < pc.parts; i += 256u) s += P[i];
  part[l] = s;
  barrier();
  for (uint w = 128u; w > 0u; w >>= 1) {
    if (l < w) part[l] += part[l + w];
    barrier();
  }
  if (l == 0u) {
    float t = part[0];
    S[0] = t;
    S[1] = (isnan(t) || isinf(t)) ? 0.0 : 1.0;
  }
}
