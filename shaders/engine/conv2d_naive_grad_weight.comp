#version 450
#extension GL_GOOGLE_include_directive : require
// Plain conv2d weight/bias gradient, pass 1 of 2: invocation (e, chunk) sums, over the
// output pixels [chunk * chunk_px, (chunk + 1) * chunk_px) of the flattened N*Ho*Wo range,
// g * x for weight element e (e < cout*cin*k*k) or g for the bias (the cout entries after
// the weights), into partial[chunk * n_entries + e]. conv2d_reduce_partials.comp sums the
// chunks in a fixed order. Loops: chunk_px per invocation.
#include "common.glsl"
layout(local_size_x = 64) in;
TENSOR_BUFFER_RO(0, DY)
TENSOR_BUFFER_RO(1, Yf)
TENSOR_BUFFER_RO(2, X)
TENSOR_BUFFER(3, P)
layout(push_constant) uniform PC {
  uint dy_off, dy_cs, dy_ns, y_off, y_cs, y_ns, x_off, x_cs, x_ns, p_off;
  uint n, cin, h, w, cout, ho, wo;
  uint k, stride, dil, pad, lrelu, chunk_px;
} pc;
void main() {
  uint e = gl_GlobalInvocationID.x, chunk = gl_GlobalInvocationID.y;
  uint kk = pc.k * pc.k, nw = pc.cout * pc.cin * kk, ne = nw + pc.cout;
  if (e >= ne) return;
  bool bias = e >= nw;
  uint co = bias ? e - nw : e / (pc.cin * kk);
  uint r = e - co * pc.cin * kk, ci = bias ? 0u : r / kk, t = r - ci * kk;
  int ky = int(t / pc.k), kx = int(t - uint(ky) * pc.k);
  uint hwo = pc.ho * pc.wo, total = pc.n * hwo;
  uint p0 = chunk * pc.chunk_px, p1 = min(total, p0 + pc.chunk_px);
  float s = 0.0;
  for (uint q = p0; q < p1; ++q) {
    uint n = q / hwo, o = q - n * hwo;
    int oy = int(o / pc.wo), ox = int(o - uint(oy) * pc.wo);
    float g = DY[pc.dy_off + n * pc.dy_ns + co * pc.dy_cs + o];
    if (pc.lrelu != 0u) g *= lrelu_grad_from_output(Yf[pc.y_off + n * pc.y_ns + co * pc.y_cs + o]);
    if (bias) {
      s += g;
    } else {
      int iy = oy * int(pc.stride) + ky * int(pc.dil) - int(pc.pad);
      int ix = ox * int(pc.stride) + kx * int(pc.dil) - int(pc.pad);
      if (iy >= 0 && iy < int(pc.h) && ix >= 0 && ix < int(pc.w))
        s += g * X[pc.x_off + n * pc.x_ns + ci * pc.x_cs + uint(iy) * pc.w + uint(ix)];
    }
  }
  P[pc.p_off + chunk * ne + e] = s;
}
