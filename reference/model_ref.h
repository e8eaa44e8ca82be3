#pragma once
// Double-precision reference of the whole OccInpFlow forward (SPEC §2, §3), composed from
// the reference ops (conv2d, correlation, warp, resize, avgpool, occlusion masks) and
// written as plainly as the SPEC reads. Independent of net/: the network's widths come
// from the parameter shapes alone (each conv checks that its input has the channels its
// weight expects), the rest from ModelRefOptions.
#include <map>
#include <string>
#include <vector>

#include "reference/loss_ref.h"
#include "reference/ref_tensor.h"

namespace occ::ref {

// SPEC §8 names -> values: `X.weight` as {cout, cin, k, k} (OIHW), `X.bias` as
// {1, cout, 1, 1}. The number of estimator / context convs is the number of names present.
using ParamMap = std::map<std::string, RefTensor>;

struct ModelRefOptions {
  bool refine = true;         // the refinement blocks (off: V = U everywhere, no final block)
  bool final_refine = false;  // the full-resolution refinement (only with refine)
  int search_radius = 4;
  bool corr_normalize = true;  // SPEC §2.2 step 3 `moments` (false: `none`)
  std::vector<int> context_dilations = {1, 2, 4, 8, 16, 1};
  double alpha1 = 0.05, alpha2 = 0.5;
  // Occlusion masks held fixed, per refinement block (index = decoded level 0..4, 5 = the
  // final block; 2N x 1 x h x w). A missing index or an empty tensor computes the mask
  // (SPEC §3) from this run's U. Used to compare against an implementation whose float32
  // threshold compare fell the other way on a near-tie, and for finite differences (no
  // gradient flows through M, so M is a constant of the function being differentiated).
  std::vector<RefTensor> fixed_masks;
};

struct ModelRefLevel {
  int level = 0;  // decoded level i (0 = 1/64), 5 = the final full-resolution block
  RefTensor U, V, fprime;
  // Refinement only: the mask used (held or computed), the appearance flow, and the mask
  // this run computes from U with both sides of the compare (for near-tie margins).
  RefTensor M, A;
  OcclusionRef occ;
};

struct ModelRefOutputs {
  RefTensor flow;  // 2N x 2 x H x W: [V_f; V_b]
  std::vector<ModelRefLevel> levels;
};

// images: 2N x 3 x H x W = [I1; I2], H and W multiples of 64 (SPEC §1).
ModelRefOutputs model_forward(const ParamMap& params, const RefTensor& images,
                              const ModelRefOptions& opt);

// AppFlowNet-Lite (SPEC §2.4) on its 2N x (Nc + 4) x h x w input; the scale-1 A (before the
// mask multiply), odd sizes by the crop rule.
RefTensor appflow_forward(const ParamMap& params, const RefTensor& x, const ModelRefOptions& opt);

// Channel concatenation (same n, h, w).
RefTensor concat_channels(const std::vector<const RefTensor*>& parts);

}  // namespace occ::ref
