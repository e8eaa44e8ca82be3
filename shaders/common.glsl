// Shared helpers for every compute shader. Tensors are float32 NCHW; each binding is a
// flat float array and the host passes an element offset (alignment remainder + view).
#ifndef OCCFLOW_COMMON_GLSL
#define OCCFLOW_COMMON_GLSL

#define LRELU_SLOPE 0.1

float lrelu(float x) { return x > 0.0 ? x : LRELU_SLOPE * x; }
// Derivative by the output's sign: LReLU keeps the sign, and LReLU'(0) = 0.1 (SPEC §1).
float lrelu_grad_from_output(float y) { return y > 0.0 ? 1.0 : LRELU_SLOPE; }

#define TENSOR_BUFFER(binding_, name_) \
  layout(std430, set = 0, binding = binding_) buffer name_##_buf { float name_[]; };
#define TENSOR_BUFFER_RO(binding_, name_) \
  layout(std430, set = 0, binding = binding_) readonly buffer name_##_buf { float name_[]; };
#define TENSOR_BUFFER_WO(binding_, name_) \
  layout(std430, set = 0, binding = binding_) writeonly buffer name_##_buf { float name_[]; };

#endif
