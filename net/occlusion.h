#pragma once
// The forward-backward occlusion masks of SPEC §3: one kernel (shaders/net/
// occlusion_masks.comp) and its graph op, used by the network (M feeds the inpainting
// network) and by the loss (M and M_Omega weight its terms). No gradient flows through
// the masks (SPEC §2.3).
#include "engine/graph/graph.h"
#include "engine/runtime/recorder.h"
#include "engine/runtime/shader_set.h"
#include "engine/runtime/tensor.h"

namespace occ {
// shaders/net: the kernels of the network's own ops.
const ShaderSet& net_shaders();
}  // namespace occ

namespace occ::net {

struct OcclusionMasks {
  Value occ;           // M: 1 = occluded, 2N x 1 x H x W
  Value occ_in_frame;  // M_Omega: M where p + V(p) stays inside the frame, else 0
};

// flow2n: 2N x 2 x H x W, [V_f; V_b]. Sample n is checked against its partner n +- N with
// Vp~ = W(V_partner, V) (bilinear, zero padding): M = |V + Vp~| > alpha1 (|V| + |Vp~|) +
// alpha2. No gradient flows into the flow (the op reads it through stop_gradient).
OcclusionMasks occlusion_masks(Graph& g, Value flow2n, float alpha1 = 0.05f, float alpha2 = 0.5f);

// The kernel: occ, occ_in_frame (2N x 1 x H x W) from flow (2N x 2 x H x W); M_Omega = M
// where p + V(p) lies in [0, W-1] x [0, H-1], else 0. Any argument may be a view.
void occlusion_masks(Recorder& rec, const Tensor& flow, float alpha1, float alpha2,
                     const Tensor& occ, const Tensor& occ_in_frame);

}  // namespace occ::net
