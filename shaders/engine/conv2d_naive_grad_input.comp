#version 450
#extension GL_GOOGLE_include_directive : require
// Plain conv2d grad input, one dx element an invocation: dx = sum over the outputs that
// read it of g * w, g = dy * LReLU'(y) when the forward had a fused LReLU.
// Loops: cout * k * k per invocation.
#include "common.glsl"
layout(local_size_x = 64) in;
TENSOR_BUFFER_RO(0, DY)
TENSOR_BUFFER_RO(1, Yf)
TENSOR_BUFFER_RO(2, Wt)
TENSOR_BUFFER(3, DX)
layout(push_constant) uniform PC {
  uint dy_off, dy_cs, dy_ns, y_off, y_cs, y_ns, dx_off, dx_cs, dx_ns, w_off;
  uint n, cin, h, w, cout, ho, wo;
  uint k, stride, dil, pad, lrelu, accumulate;
} pc;
void main() {
  uint i = gl_GlobalInvocationID.x;
  uint hw = pc.h * pc.w;
  if (i >= pc.n * pc.cin * hw) return;
  uint n = i / (pc.cin * hw), r = i - n * pc.cin * hw, ci = r / hw, p = r - ci * hw;
  int iy = int(p / pc.w), ix = int(p - uint(iy) * pc.w);
  float s = 0.0;
  for (uint co = 0; co < pc.cout; ++co) {
    uint gb = pc.dy_off + n * pc.dy_ns + co * pc.dy_cs;
    uint yb = pc.y_off + n * pc.y_ns + co * pc.y_cs;
    uint wb = pc.w_off + (co * pc.cin + ci) * pc.k * pc.k;
    for (uint ky = 0; ky < pc.k; ++ky) {
      int ty = iy + int(pc.pad) - int(ky * pc.dil);
      if (ty < 0 || ty % int(pc.stride) != 0) continue;
      int oy = ty / int(pc.stride);
      if (oy >= int(pc.ho)) continue;
      for (uint kx = 0; kx < pc.k; ++kx) {
        int tx = ix + int(pc.pad) - int(kx * pc.dil);
        if (tx < 0 || tx % int(pc.stride) != 0) continue;
        int ox = tx / int(pc.stride);
        if (ox >= int(pc.wo)) continue;
        uint o = uint(oy) * pc.wo + uint(ox);
        float g = DY[gb + o];
        if (pc.lrelu != 0u) g *= lrelu_grad_from_output(Yf[yb + o]);
        s += g * Wt[wb + ky * pc.k + kx];
      }
    }
  }
  uint di = pc.dx_off + n * pc.dx_ns + ci * pc.dx_cs + p;
  DX[di] = pc.accumulate != 0u ? DX[di] + s : s;
}
