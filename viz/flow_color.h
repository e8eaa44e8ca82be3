#pragma once
// The Middlebury flow colour coding as a compute op (shader: shaders/viz/flow_color.comp; CPU
// reference: reference/flow_color_ref.h, equal to the byte). docs/RENDER.md has the details.
#include "engine/runtime/recorder.h"
#include "engine/runtime/shader_set.h"
#include "engine/runtime/tensor.h"

namespace occ {
// shaders/viz: the colour coding.
const ShaderSet& viz_shaders();
}  // namespace occ

namespace occ::viz {

// Smallest / largest accepted max_flow (the shader's fixed point is sized for this range).
inline constexpr float kMinMaxFlow = 1e-6f, kMaxMaxFlow = 1e30f;

// rgb (N,3,H,W) = colour of flow (N,2,H,W) with |V| / max_flow as saturation, values
// 0..255 (integers stored as float). valid (N,1,H,W; > 0.5 = valid) may be an undefined
// Tensor (all valid). Invalid pixels, NaN and |u| or |v| > 1e9 are black. Views allowed.
void flow_color(Recorder& rec, const Tensor& flow, const Tensor& valid, const Tensor& rgb,
                float max_flow);

}  // namespace occ::viz
