#pragma once
// SPEC §7: end-point error over all / non-occluded / occluded valid pixels and KITTI Fl-all.
// The accumulator sums pixels, so a set's figure is the pixel-weighted mean over the set.
#include <cstddef>

#include "data/types.h"

namespace occ::data {

struct FlowMetrics {
  double epe = 0;      // mean EPE over valid pixels
  double epe_noc = 0;  // over valid, non-occluded pixels (needs an occlusion mask)
  double epe_occ = 0;  // over valid, occluded pixels
  double fl_all = 0;   // percent of valid pixels with EPE > 3 px and > 5 % of |gt|
  size_t n_valid = 0, n_noc = 0, n_occ = 0;
  bool has_occ = false;
};

class MetricsAccumulator {
 public:
  // occ (1 = occluded) is optional; est must have gt's size.
  void add(const FlowField& est, const FlowField& gt, const Mask* occ = nullptr);
  FlowMetrics result() const;

 private:
  double s_all_ = 0, s_noc_ = 0, s_occ_ = 0;
  size_t n_all_ = 0, n_noc_ = 0, n_occ_ = 0, n_outlier_ = 0;
  bool has_occ_ = false;
};

FlowMetrics evaluate_flow(const FlowField& est, const FlowField& gt, const Mask* occ = nullptr);
// The trivial baseline: the metrics of V = 0 (its EPE is mean |gt|).
FlowMetrics zero_flow_metrics(const FlowField& gt, const Mask* occ = nullptr);

}  // namespace occ::data
