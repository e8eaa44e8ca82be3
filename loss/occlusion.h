#pragma once
// Occlusion masks (SPEC §3) as a graph op without gradient.
#include "engine/graph.h"

namespace occ::loss {

struct OcclusionMasks {
  Value occ;           // M: 1 = occluded, 2N x 1 x H x W
  Value occ_in_frame;  // M_Omega: M where p + V(p) stays inside the frame, else 0
};

// flow2n: 2N x 2 x H x W, [V_f; V_b]. Sample n is checked against its partner n +- N with
// Vp~ = W(V_partner, V): M = |V + Vp~| > alpha1 (|V| + |Vp~|) + alpha2. No gradient flows
// into the flow (the op reads it through stop_gradient).
OcclusionMasks occlusion_masks(Graph& g, Value flow2n, float alpha1 = 0.05f, float alpha2 = 0.5f);

}  // namespace occ::loss
