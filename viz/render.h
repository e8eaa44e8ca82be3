#pragma once
// The offline flow renderer behind `occflow render` (docs/RENDER.md): colour-coded flow
// through the flow_color shader, the colour-wheel legend, end-point-error maps, sparse
// arrows and side-by-side panels. Images are OpenCV BGR8 (cv::Mat CV_8UC3).
#include <array>
#include <cstdint>
#include <filesystem>
#include <opencv2/core.hpp>
#include <string>
#include <utility>
#include <vector>

#include "data/types.h"
#include "engine/runtime/context.h"

namespace occ::viz {

// A flow file by its extension: .flo (Middlebury) or .png (KITTI 16-bit). Throws
// data::DataError naming the file when it is missing, corrupt or of another kind.
data::FlowField read_flow_file(const std::filesystem::path& path);

// Automatic normalisation over valid pixels: the largest magnitude (robust = false) or the
// `percentile`-th percentile of the magnitudes (nearest rank: the value at index
// floor(p / 100 * (n - 1)) of the sorted magnitudes), times (1 + 1e-4) so the pixel that
// sets it is not dimmed by rounding. 1 when no valid pixel moves. Never below kMinMaxFlow.
float auto_max_flow(const data::FlowField& f, bool robust = false, double percentile = 99.0);

// The colour coding (shaders/viz/flow_color.comp on ctx's device) as BGR8; invalid pixels black.
cv::Mat colorize(Context& ctx, const data::FlowField& f, float max_flow);

// A colour-wheel disc of diameter `size`: the flow at each pixel is its offset from the
// centre, scaled so the rim is max_flow; outside the disc the pixel is left as is. Drawn
// into the bottom-right corner of `img` (size = a fifth of the smaller side, >= 24 px) with
// a thin grey rim. Coloured by the same shader as the flow.
void add_legend(Context& ctx, cv::Mat& img, float max_flow);

// The end-point-error colour of one pixel: 10 log2-spaced bins, 0.1875 px to 48 px (the
// KITTI devkit's palette, dark blue = small to dark red = large). RGB.
std::array<uint8_t, 3> epe_colour(double epe);
// Per-pixel |est - gt| over gt's valid pixels coloured by epe_colour, invalid black.
cv::Mat epe_map(const data::FlowField& est, const data::FlowField& gt);

// Arrows from every `step`-th pixel p (starting at step / 2) to p + V(p), valid pixels only,
// black with a white halo so they read on any colour.
void draw_arrows(cv::Mat& img, const data::FlowField& f, int step);

cv::Mat image_bgr(const data::Image& img);  // RGB float [0, 1] -> BGR8
cv::Mat mask_bgr(const data::Mask& m);      // 1 -> white, 0 -> black

// Tiles of one size side by side (4 px white gaps), each labelled in its top-left corner.
cv::Mat panel(const std::vector<std::pair<std::string, cv::Mat>>& tiles);

// Writes an 8-bit image (format by extension); throws data::DataError on failure.
void write_bgr(const std::filesystem::path& path, const cv::Mat& img);

}  // namespace occ::viz
