#version 450
#extension GL_GOOGLE_include_directive : require
// Plain conv2d forward, one output element an invocation (the simple, obviously correct
// version; conv2d_forward.comp is the fast one). Loops: cin * k * k per invocation.
#include "common.glsl"
layout(local_size_x = 64) in;
TENSOR_BUFFER_RO(0, X)
TENSOR_BUFFER_RO(1, Wt)
TENSOR_BUFFER_RO(2, Bs)
TENSOR_BUFFER(3, Y)
layout(push_constant) uniform PC {
  uint x_off, x_cs, x_ns, y_off, y_cs, y_ns, w_off, b_off;
  uint n, cin, h, w, cout, ho, wo;
  uint k, stride, dil, pad, lrelu;
} pc;
void main() {
  uint i = gl_GlobalInvocationID.x;
  uint hwo = pc.ho * pc.wo;
  if (i >= pc.n * pc.cout * hwo) return;
  uint n = i / (pc.cout * hwo), r = i - n * pc.cout * hwo, co = r / hwo, p = r - co * hwo;
  int oy = int(p / pc.wo), ox = int(p - uint(oy) * pc.wo);
  float s = Bs[pc.b_off + co];
  for (uint ci = 0; ci < pc.cin; ++ci) {
    uint xb = pc.x_off + n * pc.x_ns + ci * pc.x_cs;
    uint wb = pc.w_off + (co * pc.cin + ci) * pc.k * pc.k;
    for (uint ky = 0; ky < pc.k; ++ky) {
      int iy = oy * int(pc.stride) + int(ky * pc.dil) - int(pc.pad);
      if (iy < 0 || iy >= int(pc.h)) continue;
      for (uint kx = 0; kx < pc.k; ++kx) {
        int ix = ox * int(pc.stride) + int(kx * pc.dil) - int(pc.pad);
        if (ix < 0 || ix >= int(pc.w)) continue;
        s += Wt[wb + ky * pc.k + kx] * X[xb + uint(iy) * pc.w + uint(ix)];
      }
    }
  }
  Y[pc.y_off + n * pc.y_ns + co * pc.y_cs + p] = pc.lrelu != 0u ? lrelu(s) : s;
}
