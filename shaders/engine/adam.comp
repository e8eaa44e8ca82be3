#version 450
#extension GL_GOOGLE_include_directive : require
// Adam with decoupled weight decay, over the whole parameter buffer in one dispatch,
// in PyTorch's AdamW order. Hyperparameters come from a host-written control block (the
// command buffer is recorded once); the update is skipped when the control block disables
// it (lr = 0) or when the gradient statistics flagged a non-finite gradient.
#include "common.glsl"
layout(local_size_x = 256) in;
TENSOR_BUFFER(0, P)
TENSOR_BUFFER_RO(1, G)
TENSOR_BUFFER(2, M)
TENSOR_BUFFER(3, V)
TENSOR_BUFFER_RO(4, S)
TENSOR_BUFFER_RO(5, C)  // lr, beta1, beta2, eps, wd, step_size = lr / bc1, sqrt(bc2), enabled
layout(push_constant) uniform PC { uint n; } pc;
void main() {
  uint i = gl_GlobalInvocationID.x;
  if (i >= pc.n || C[7] == 0.0 || S[1] == 0.0) return;
  float lr = C[0], b1 = C[1], b2 = C[2], eps = C[3], wd = C[4];
  float g = G[i];
  float p = P[i] * (1.0 - lr * wd);
  float m = b1 * M[i] + (1.0 - b1) * g;
  float v = b2 * V[i] + (1.0 - b2) * g * g;
  M[i] = m;
  V[i] = v;
  P[i] = p - C[5] * (m / (sqrt(v) / C[6] + eps));
}
