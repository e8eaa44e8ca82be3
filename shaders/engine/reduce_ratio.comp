#version 450
#extension GL_GOOGLE_include_directive : require
// out = out / (d + eps): turns a weighted sum into the losses' normalised form
// sum(m * e) / (sum(m) + eps) once both sums are reduced (engine/ops/reduce.h
// weighted_mean).
#include "common.glsl"
layout(local_size_x = 1) in;
TENSOR_BUFFER_RO(0, D)
TENSOR_BUFFER(1, OUT)
layout(push_constant) uniform PC {
  uint d_off, out_off;
  float eps;
} pc;
void main() {
  OUT[pc.out_off] = OUT[pc.out_off] / (D[pc.d_off] + pc.eps);
}
