#pragma once
// CPU references of the Middlebury flow colour coding (shaders/viz/flow_color.comp, SPEC §8).
//
// - flow_color_pixel: the definition the shader implements, step for step (two correctly
//   rounded float products, then integer CORDIC and fixed point), so shader and CPU agree to
//   the byte on every device.
// - flow_color_classic: the classic formula of Baker et al. (Scharstein's colorcode.cpp /
//   computeColor.m) in double precision, with round-to-nearest instead of truncation. The
//   fixed-point definition stays within one level of it (checked by the conformance suite),
//   except right at its two discontinuities: the hue seam at the "right" direction and the
//   dimming step at |V| = max_flow.
#include <array>
#include <cstdint>

#include "reference/ref_tensor.h"

namespace occ::ref {

constexpr int kWheelColours = 55;  // RY 15, YG 6, GC 4, CB 11, BM 13, MR 6
// The classic wheel: entry i of a segment of length L ramps as floor(255 i / L).
const std::array<std::array<int, 3>, kWheelColours>& middlebury_wheel();

// 1 / max_flow as the host passes it to the shader (float division, host side).
float flow_color_inv_max(float max_flow);

// RGB 0..255 of one flow vector; black when !valid, NaN or |u| or |v| > 1e9.
std::array<uint8_t, 3> flow_color_pixel(float u, float v, bool valid, float inv_max);

// The classic colour in double: 255 * col per channel before rounding (0 when invalid).
std::array<double, 3> flow_color_classic(double u, double v, bool valid, double max_flow);

// flow (N,2,H,W), valid (N,1,H,W; > 0.5 valid) or nullptr -> rgb (N,3,H,W) in 0..255.
RefTensor flow_color(const RefTensor& flow, const RefTensor* valid, float max_flow);

}  // namespace occ::ref
