#pragma once
// Double-precision references of the loss kernels (loss/kernels.h, net/occlusion.h; SPEC §3, §5),
// written plainly. Batch convention: 2N samples, the first N the forward direction.
#include <vector>

#include "reference/ref_tensor.h"

namespace occ::ref {

double psi(double x);       // (|x| + 0.01)^0.4
double psi_grad(double x);  // 0 at x = 0 (SPEC §1)

// Occlusion masks (SPEC §3). lhs / rhs are the two sides of the threshold compare and
// frame_margin the signed distance of p + V(p) to the closed frame [0, W-1] x [0, H-1]
// (>= 0 inside), per pixel (2N x 1 x H x W), so a test can tell near-ties apart.
struct OcclusionRef {
  RefTensor occ, occ_in_frame, lhs, rhs, frame_margin;
};
OcclusionRef occlusion_masks(const RefTensor& flow, double alpha1, double alpha2);

// w = (complement_a ? 1 - a : a) * b, a missing mask counting as 1.
struct WeightsRef {
  const RefTensor* a = nullptr;
  const RefTensor* b = nullptr;
  bool complement_a = false;
  double at(int n, int y, int x) const;
};

// A normalised term's sums per direction (0: forward half, 1: backward half): the weighted
// error num and the weight den (before the + 1e-6).
struct TermSums {
  double num[2] = {0, 0}, den[2] = {0, 0};
};

// Masked psi-mean: sum_dir sum w mean_c psi(a - b) / (sum w + 1e-6). With grad_a / grad_b
// given, they receive gout * dL/da, gout * dL/db; with sums, the per-direction sums.
double psi_loss(const RefTensor& a, const RefTensor& b, const WeightsRef& w, int half_batch,
                double gout = 1.0, RefTensor* grad_a = nullptr, RefTensor* grad_b = nullptr,
                TermSums* sums = nullptr);

// Census loss (7x7 on grey 0..255, soft Hamming, psi, border 3), per-pixel and direct.
double census_grey(const RefTensor& img, int n, int y, int x);  // 0 outside
double census_distance(const RefTensor& a, const RefTensor& b, int n, int y, int x);
double census_loss(const RefTensor& a, const RefTensor& b, const WeightsRef& w, int half_batch,
                   double gout = 1.0, RefTensor* grad_a = nullptr, RefTensor* grad_b = nullptr,
                   TermSums* sums = nullptr);

// Smoothness: per direction mean|dx V| + mean|dy V| over N*2*H*(W-1) and N*2*(H-1)*W
// difference elements. edge > 0 (not SPEC) weights each difference by
// exp(-edge * mean_c |dI|), the same difference of `image` (2N x 3 x H x W).
double smoothness_loss(const RefTensor& flow, int half_batch, double gout = 1.0,
                       RefTensor* grad = nullptr, const RefTensor* image = nullptr,
                       double edge = 0.0);

// y = x * (1 - mask), mask 1 channel.
RefTensor mask_out(const RefTensor& x, const RefTensor& mask);

}  // namespace occ::ref
