#pragma once
// The forward-backward occlusion mask of SPEC §3 as a graph op without gradient, for the
// 2N-batched flows [V_f; V_b] (each sample checked against its partner n +- N).
#include "engine/graph.h"

namespace occ::net {

Value occlusion_mask(Graph& g, Value flow2n, float alpha1, float alpha2);

}  // namespace occ::net
