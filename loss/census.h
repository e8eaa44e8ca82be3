#pragma once
// Census loss L_c (SPEC §5) as a graph op: 7x7 census transform on grey = 255 (0.2989 R +
// 0.5870 G + 0.1140 B), t = d / sqrt(0.81 + d^2), soft Hamming distance sum (t - t~)^2 /
// (0.1 + (t - t~)^2), psi, weight w * border (border = 0 within 3 pixels of the image edge),
// normalised per direction by sum(w * border) + 1e-6. Same weights and batch convention as
// loss::photometric; images must be RGB (3 channels). Gradients into second_warped and, when
// it needs one, into first. Returns a [1] value.
#include "engine/graph/graph.h"

namespace occ::loss {

Value census(Graph& g, Value first, Value second_warped, Value weight_a, Value weight_b,
             int half_batch, bool complement_a = false, Value* norm = nullptr);

}  // namespace occ::loss
