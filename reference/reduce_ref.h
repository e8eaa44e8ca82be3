#pragma once
// Double-precision references of engine/ops/reduce.h (sum, mean, weighted sum, per-sample
// sums, sum of squares, all-finite, and the backward of sum / mean / weighted sum).
#include <vector>

#include "reference/ref_tensor.h"

namespace occ::ref {

double sum(const RefTensor& x);
double mean(const RefTensor& x);
// sum of x * w, w of x's shape or 1 channel broadcast over x's channels.
double weighted_sum(const RefTensor& x, const RefTensor& w);
// sum(x * w) / (sum(w) + eps), sum(w) over w's own elements.
double weighted_mean(const RefTensor& x, const RefTensor& w, double eps);
std::vector<double> sum_per_sample(const RefTensor& x);
double sum_squares(const std::vector<RefTensor>& xs);
bool all_finite(const std::vector<RefTensor>& xs);

// Gradients by x of g * sum(x), g * mean(x), g * weighted_sum(x, w) and
// g * weighted_mean(x, w, eps).
RefTensor sum_backward(double g, Shape s);
RefTensor mean_backward(double g, Shape s);
RefTensor weighted_sum_backward(double g, const RefTensor& w, Shape s);
RefTensor weighted_mean_backward(double g, const RefTensor& w, Shape s, double eps);

}  // namespace occ::ref
