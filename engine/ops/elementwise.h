#pragma once
// Elementwise ops (shader: shaders/engine/axpby.comp). Output views may alias nothing but
// themselves; `accumulate` adds into y instead of overwriting (gradient accumulation).
#include "engine/runtime/recorder.h"
#include "engine/runtime/tensor.h"

namespace occ::ops {

// y (+)= alpha * a + beta * b, with b either a's shape or 1 channel (broadcast).
void axpby(Recorder& rec, const Tensor& a, float alpha, const Tensor& b, float beta,
           const Tensor& y, bool accumulate = false);
// y (+)= alpha * a
void scale(Recorder& rec, const Tensor& a, float alpha, const Tensor& y, bool accumulate = false);
// y (+)= a + b
inline void add(Recorder& rec, const Tensor& a, const Tensor& b, const Tensor& y,
                bool accumulate = false) {
  axpby(rec, a, 1.0f, b, 1.0f, y, accumulate);
}
// y (+)= alpha * a * b, with b either a's shape or 1 channel (a mask broadcast over channels).
void multiply(Recorder& rec, const Tensor& a, const Tensor& b, const Tensor& y, float alpha = 1.0f,
              bool accumulate = false);
// y = value everywhere (also on views).
void fill(Recorder& rec, const Tensor& y, float value);

}  // namespace occ::ops
