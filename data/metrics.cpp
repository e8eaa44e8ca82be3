#include "data/metrics.h"

#include <cmath>
#include <stdexcept>

namespace occ::data {

void MetricsAccumulator::add(const FlowField& est, const FlowField& gt, const Mask* occ,
                             const Mask* oof) {
  if (est.w != gt.w || est.h != gt.h)
    throw std::invalid_argument("evaluate_flow: estimate and ground truth differ in size");
  if (occ && (occ->w != gt.w || occ->h != gt.h))
    throw std::invalid_argument("evaluate_flow: occlusion mask differs in size");
  if (oof && (oof->w != gt.w || oof->h != gt.h))
    throw std::invalid_argument("evaluate_flow: out-of-frame mask differs in size");
  if (occ) has_occ_ = true;
  if (oof) has_oof_ = true;
  const size_t np = size_t(gt.w) * gt.h;
  for (size_t i = 0; i < np; ++i) {
    if (!gt.valid[i]) continue;
    double du = double(est.u()[i]) - gt.u()[i], dv = double(est.v()[i]) - gt.v()[i];
    double e = std::sqrt(du * du + dv * dv);
    double mag = std::sqrt(double(gt.u()[i]) * gt.u()[i] + double(gt.v()[i]) * gt.v()[i]);
    s_all_ += e;
    ++n_all_;
    if (e > 3.0 && e > 0.05 * mag) ++n_outlier_;
    const bool out = oof && oof->data[i];
    if (out) {
      s_oof_ += e;
      ++n_oof_;
    }
    if (occ) {
      if (occ->data[i]) {
        s_occ_ += e;
        ++n_occ_;
        if (oof && !out) {
          s_occ_in_ += e;
          ++n_occ_in_;
        }
      } else {
        s_noc_ += e;
        ++n_noc_;
      }
    }
  }
}

FlowMetrics MetricsAccumulator::result() const {
  FlowMetrics m;
  m.n_valid = n_all_;
  m.n_noc = n_noc_;
  m.n_occ = n_occ_;
  m.n_oof = n_oof_;
  m.n_occ_in = n_occ_in_;
  m.has_occ = has_occ_;
  m.has_oof = has_oof_;
  m.epe = n_all_ ? s_all_ / double(n_all_) : 0.0;
  m.epe_noc = n_noc_ ? s_noc_ / double(n_noc_) : 0.0;
  m.epe_occ = n_occ_ ? s_occ_ / double(n_occ_) : 0.0;
  m.epe_oof = n_oof_ ? s_oof_ / double(n_oof_) : 0.0;
  m.epe_occ_in = n_occ_in_ ? s_occ_in_ / double(n_occ_in_) : 0.0;
  m.fl_all = n_all_ ? 100.0 * double(n_outlier_) / double(n_all_) : 0.0;
  return m;
}

FlowMetrics evaluate_flow(const FlowField& est, const FlowField& gt, const Mask* occ,
                          const Mask* oof) {
  MetricsAccumulator a;
  a.add(est, gt, occ, oof);
  return a.result();
}

FlowMetrics zero_flow_metrics(const FlowField& gt, const Mask* occ, const Mask* oof) {
  FlowField zero(gt.w, gt.h);
  return evaluate_flow(zero, gt, occ, oof);
}

}  // namespace occ::data
