#pragma once
// Double-precision reference of engine/ops/pool.h (2x2 average pooling).
#include "reference/ref_tensor.h"

namespace occ::ref {

// 2x2 average pooling, stride 2, output floor(h / 2) x floor(w / 2) (avg_pool2d(2)).
RefTensor avgpool2x2(const RefTensor& x);
// Its gradient by x (an odd last row or column gets 0).
RefTensor avgpool2x2_backward(const RefTensor& dy, Shape in);

}  // namespace occ::ref
