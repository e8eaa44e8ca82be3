#include "train/validator.h"

#include <chrono>

namespace occ::train {
namespace {

net::ImageView view(const data::Image& img) {
  return {img.w, img.h, img.data.data()};
}

}  // namespace

Validator::Validator(Context& ctx, const net::ModelConfig& cfg,
                     std::shared_ptr<const data::Dataset> ds, float alpha1, float alpha2)
    : ds_(std::move(ds)), predictor_(ctx, cfg, {{}, true, alpha1, alpha2, {}}) {}

data::FlowField Validator::predict(const data::Image& a, const data::Image& b) {
  net::FlowPrediction p = predictor_.predict(view(a), view(b));
  data::FlowField out;
  out.w = p.w;
  out.h = p.h;
  out.data = std::move(p.flow);
  out.valid.assign(size_t(p.w) * p.h, 1);
  return out;
}

ValidationResult Validator::run(const Graph& trained, bool refine) {
  auto t0 = std::chrono::steady_clock::now();
  predictor_.set_refine(refine);
  predictor_.use_weights_of(trained);
  data::MetricsAccumulator acc, zero;
  ValidationResult r;
  for (size_t i = 0; i < ds_->size(); ++i) {
    data::Sample s = ds_->get(i);
    if (!s.flow) continue;
    data::FlowField est = predict(s.img1, s.img2);
    const data::Mask* occ = s.occ ? &*s.occ : nullptr;
    const data::Mask* oof = s.oof ? &*s.oof : nullptr;
    acc.add(est, *s.flow, occ, oof);
    data::FlowField z = est;
    std::fill(z.data.begin(), z.data.end(), 0.0f);
    zero.add(z, *s.flow, occ, oof);
    ++r.pairs;
  }
  r.metrics = acc.result();
  r.zero = zero.result();
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return r;
}

}  // namespace occ::train
