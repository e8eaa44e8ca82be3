#pragma once
// Smoothness loss L_s (SPEC §5) as a graph op, first order at full resolution:
//   L = sum_dir mean|dx V| + mean|dy V|
// over both channels of the direction's N samples; the means divide by the number of
// difference elements, N*2*H*(W-1) for dx and N*2*(H-1)*W for dy (a term without elements,
// W = 1 or H = 1, is 0). d|x|/dx = 0 at 0. flow2n: 2N x 2 x H x W. Returns a [1] value.
// Not SPEC: edge > 0 weights each difference by exp(-edge * mean_c |dI|), the same
// difference of `image` (2N x 3 x H x W, [I1; I2]: the frame each flow starts in; it gets
// no gradient). edge 0 is SPEC's L_s and takes no image.
#include "engine/graph/graph.h"

namespace occ::loss {

Value smoothness(Graph& g, Value flow2n, int half_batch, Value image = {}, float edge = 0.0f);

}  // namespace occ::loss
