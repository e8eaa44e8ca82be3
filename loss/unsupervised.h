#pragma once
// The total unsupervised loss of SPEC §5 on the network's outputs, with the ablation
// switches of SPEC §6. Everything is batched as 2N: [forward direction; backward].
#include "engine/graph/graph.h"
#include "net/model.h"

namespace occ::loss {

struct Switches {
  bool bdw = true;                 // boundary dilated warp from the raw frames (SPEC §4)
  bool exclude_occlusion = false;  // photometric/census weight (1 - M_Omega)
  bool inpainting = false;         // L_a (needs the refinement block's outputs)
};

struct Lambdas {
  float photo = 1.0f, census = 0.01f, inpaint = 1.0f, smooth = 0.05f;
  // Not SPEC: L_s's edge weighting, exp(-smooth_edge * mean_c |dI|) on each difference
  // (loss/smoothness.h); 0 keeps SPEC's unweighted L_s.
  float smooth_edge = 0.0f;
  // Not SPEC: the weight of a multi-scale term. Each decoded level coarser than 1/4 has
  // its flow upsampled to full resolution and put through the photometric and census
  // terms: photo * L_p + census * L_c, with BDW's validity as the only weight. The total
  // gains multiscale * the sum over those levels. 0 keeps SPEC's total (docs/LOSSES.md).
  float multiscale = 0.0f;
};

struct LossInputs {
  Value first;       // 2N x 3 x H x W: [I1; I2], un-jittered crops
  Value second;      // 2N x 3 x H x W: [I2; I1] (the plain warp's source, bdw off)
  Value raw_second;  // 2N x 3 x Hr x Wr: [raw2; raw1] (the BDW source)
  Value p0;          // 2N x 2 x 1 x 1: the crop offset in the raw window, x then y
};

struct LossTerms {
  Value photo, census, inpaint, smooth, total;  // [1] each; inpaint invalid when off
  // [1]: the multi-scale sum before its weight (lambdas.multiscale); invalid when off.
  Value multiscale;
  Value occ, occ_in_frame;  // masks of the output flows, 2N x 1 x H x W
  Value warped, valid;      // I2~ (2N x 3) and its validity (bdw only)
  // [1]: the fraction of pixels whose BDW sample position p + V(p) stays inside the raw
  // frame (bdw only): near 0 is the degenerate minimum where the normalised photometric
  // and census terms vanish (docs/TRAINING.md).
  Value in_frame;
  // The [4] `norm` of every normalised term (photometric, census, each inpainting level),
  // in that order: a data-parallel run adds them across ranks between the forward and the
  // backward pass, so every rank's gradient is its share of the global batch's
  // (train/batch_sums.h). The multi-scale term's come last, a photometric and a census
  // one a level, from index multiscale_norms_from.
  std::vector<Value> norms;
  size_t multiscale_norms_from = 0;
};

// `batch_share`: the fraction of the global batch this process holds (1 / ranks in a
// data-parallel run). The mean terms (smoothness) enter the total scaled by it, so the
// ranks' gradients add up to the global batch's; 1 keeps SPEC's total unchanged.

LossTerms unsupervised_loss(Graph& g, const net::ModelOutputs& out, const LossInputs& in,
                            const Switches& sw, const Lambdas& lambdas, float alpha1 = 0.05f,
                            float alpha2 = 0.5f, float batch_share = 1.0f);

}  // namespace occ::loss
