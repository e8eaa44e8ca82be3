#pragma once
// SPEC §7: end-point error over all / non-occluded / occluded valid pixels and KITTI Fl-all.
// Where a dataset marks the pixels whose point leaves the frame (synth, layered), the
// occluded ones split further into out-of-frame and occluded-in-frame: the two kinds of
// occlusion that boundary dilated warping and inpainting address (issue 33's ablation).
// The accumulator sums pixels, so a set's figure is the pixel-weighted mean over the set.
#include <cstddef>

#include "data/types.h"

namespace occ::data {

struct FlowMetrics {
  double epe = 0;         // mean EPE over valid pixels
  double epe_noc = 0;     // over valid, non-occluded pixels (needs an occlusion mask)
  double epe_occ = 0;     // over valid, occluded pixels
  double epe_oof = 0;     // over valid pixels whose point leaves the frame (needs an oof mask)
  double epe_occ_in = 0;  // over valid, occluded pixels whose point stays in the frame
  double fl_all = 0;      // percent of valid pixels with EPE > 3 px and > 5 % of |gt|
  size_t n_valid = 0, n_noc = 0, n_occ = 0, n_oof = 0, n_occ_in = 0;
  bool has_occ = false, has_oof = false;
};

class MetricsAccumulator {
 public:
  // occ (1 = occluded) and oof (1 = out of frame) are optional; est must have gt's size.
  // An oof pixel counts in epe_oof, and also in epe_occ when occ marks it (in the
  // generators' masks every oof pixel is occluded); epe_occ_in needs both masks.
  void add(const FlowField& est, const FlowField& gt, const Mask* occ = nullptr,
           const Mask* oof = nullptr);
  FlowMetrics result() const;

 private:
  double s_all_ = 0, s_noc_ = 0, s_occ_ = 0, s_oof_ = 0, s_occ_in_ = 0;
  size_t n_all_ = 0, n_noc_ = 0, n_occ_ = 0, n_oof_ = 0, n_occ_in_ = 0, n_outlier_ = 0;
  bool has_occ_ = false, has_oof_ = false;
};

FlowMetrics evaluate_flow(const FlowField& est, const FlowField& gt, const Mask* occ = nullptr,
                          const Mask* oof = nullptr);
// The trivial baseline: the metrics of V = 0 (its EPE is mean |gt|).
FlowMetrics zero_flow_metrics(const FlowField& gt, const Mask* occ = nullptr,
                              const Mask* oof = nullptr);

}  // namespace occ::data
