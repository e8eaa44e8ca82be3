#pragma once
// Photometric loss L_p (SPEC §5) as a graph op: per pixel e = mean_c psi(first - second_warped)
// with psi(x) = (|x| + 0.01)^0.4, weighted by w = (complement_a ? 1 - weight_a : weight_a) *
// weight_b (an invalid Value counts as 1), normalised per direction:
//   L = sum_dir sum w e / (sum w + 1e-6), dir = samples [0, N) and [N, 2N).
// first, second_warped: 2N x C x H x W ([I1; I2] and [W(I2, V_f); W(I1, V_b)]); weights
// 2N x 1 x H x W, no gradient. Gradients flow into second_warped and, when it needs one,
// into first. Returns a [1] value.
//   exclude_occlusion on:  photometric(g, first, warped, m_omega, valid, N, true)
//   exclude_occlusion off: photometric(g, first, warped, valid, {}, N)
// `norm`, when given, receives the term's [4] normalisers and numerators (loss/kernels.h).
#include "engine/graph/graph.h"

namespace occ::loss {

Value photometric(Graph& g, Value first, Value second_warped, Value weight_a, Value weight_b,
                  int half_batch, bool complement_a = false, Value* norm = nullptr);

}  // namespace occ::loss
