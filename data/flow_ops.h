#pragma once
// CPU references of the SPEC §1 sampling conventions, for tests, augmentation and the
// evaluator: bilinear sampling with zero padding and the backward warp.
#include "data/types.h"

namespace occ::data {

// S(X, q) on one plane: bilinear over the 4 integer neighbours, x0 = floor(qx); a
// neighbour outside the plane contributes 0.
float sample_bilinear(const float* plane, int w, int h, float qx, float qy);

// W(X, V)(p) = S(X, p + V(p)) for every channel (SPEC §1).
Image warp_image(const Image& img, const FlowField& flow);

// 1 where p + V(p) lies in [0, W-1] x [0, H-1] (closed, SPEC §3).
Mask in_frame_mask(const FlowField& flow);

// grey = 0.2989 R + 0.5870 G + 0.1140 B, scaled to 0..255 (SPEC §5), planar h x w.
std::vector<float> grey255(const Image& img);

// Mean |grey(a) - grey(b)| over pixels where weight != 0 (NaN when there are none).
double grey_mae(const Image& a, const Image& b, const Mask& weight);

// Flip a flow field (and negate the matching component), an image or a mask in place.
void flip_image(Image& img, bool horizontal);
void flip_flow(FlowField& f, bool horizontal);
void flip_mask(Mask& m, bool horizontal);

}  // namespace occ::data
