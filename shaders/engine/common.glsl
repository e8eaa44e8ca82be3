// Shared helpers for every compute shader. Tensors are float32 NCHW; each binding is a
// flat float array and the host passes an element offset (alignment remainder + view).
#ifndef OCCFLOW_COMMON_GLSL
#define OCCFLOW_COMMON_GLSL
// Texel buffers as textureBuffer (no sampler): SPIR-V 1.6 / Vulkan 1.3's validation refuses
// a sampled image of Dim Buffer, which samplerBuffer makes.
#extension GL_EXT_samplerless_texture_functions : require

#define LRELU_SLOPE 0.1

float lrelu(float x) { return x > 0.0 ? x : LRELU_SLOPE * x; }
// Derivative by the output's sign: LReLU keeps the sign, and LReLU'(0) = 0.1 (SPEC §1).
float lrelu_grad_from_output(float y) { return y > 0.0 ? 1.0 : LRELU_SLOPE; }

// a / b for a < 2^24 with inv_b = 1 / b (the host passes it): float(a) is exact, so the float
// quotient is off by one at most and one correction makes it exact. On lavapipe a vector
// integer division by a runtime value is a per-lane loop.
uint div_small(uint a, uint b, float inv_b) {
  const uint q = uint(float(a) * inv_b);
  return q * b > a ? q - 1u : (q + 1u) * b <= a ? q + 1u : q;
}

#define TENSOR_BUFFER(binding_, name_) \
  layout(std430, set = 0, binding = binding_) buffer name_##_buf { float name_[]; };
#define TENSOR_BUFFER_RO(binding_, name_) \
  layout(std430, set = 0, binding = binding_) readonly buffer name_##_buf { float name_[]; };
#define TENSOR_BUFFER_WO(binding_, name_) \
  layout(std430, set = 0, binding = binding_) writeonly buffer name_##_buf { float name_[]; };

// Read-only inputs bound as uniform texel buffers (the kernel's texel mask; the host binds
// in_texels / in_texels4), read with FETCH1 (R32F views: a float) or FETCH4 (RGBA32F
// views: a vec4). Each such shader is also compiled with OCC_TEXELS_AS_STORAGE, which
// reads the same bytes from a read-only storage buffer (the same range and indices): the
// recorder takes that variant where a binding has more texels than the device's
// maxTexelBufferElements (65,536 at the Vulkan minimum).
#ifdef OCC_TEXELS_AS_STORAGE
#define TEXELS(binding_, name_) \
  layout(std430, set = 0, binding = binding_) readonly buffer name_##_tb { float name_##_d[]; };
#define FETCH1(name_, i_) (name_##_d[(i_)])
#define FETCH4(name_, i_)                                                       \
  vec4(name_##_d[4u * uint(i_)], name_##_d[4u * uint(i_) + 1u], name_##_d[4u * uint(i_) + 2u], \
       name_##_d[4u * uint(i_) + 3u])
#else
#define TEXELS(binding_, name_) layout(set = 0, binding = binding_) uniform textureBuffer name_;
#define FETCH1(name_, i_) (texelFetch(name_, int(i_)).x)
#define FETCH4(name_, i_) (texelFetch(name_, int(i_)))
#endif

#endif
