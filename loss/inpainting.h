#pragma once
// The inpainting loss's pieces (SPEC §5, L_a), per decoded level:
//   Q1  = inpainting_source(g, I1s, M)            (= I1^(s) (1 - M), no gradient into M)
//   Q1~ = W(Q1, A)                                 (the caller's warp op, gradient into A)
//   L   = masked_psi(g, I1s, Q1~, M, N)           (sum M psi-mean / (sum M + 1e-6) per dir)
// All batched as 2N (forward then backward direction); M is 2N x 1 x H x W.
#include "engine/graph/graph.h"

namespace occ::loss {

// sum_dir sum_p weight(p) mean_c psi(a - b) / (sum_p weight + 1e-6); gradient into b (and a
// when it needs one), none into weight. Returns a [1] value.
Value masked_psi(Graph& g, Value a, Value b, Value weight, int half_batch, Value* norm = nullptr);

// image * (1 - mask), mask 1 channel broadcast; gradient into image only.
Value inpainting_source(Graph& g, Value image, Value mask);

}  // namespace occ::loss
