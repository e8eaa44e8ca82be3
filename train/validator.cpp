#include "train/validator.h"

#include <chrono>

#include "engine/transfer.h"

namespace occ::train {

std::vector<float> pad_replicate(const data::Image& img, int ph, int pw) {
  std::vector<float> out(size_t(3) * ph * pw);
  for (int c = 0; c < 3; ++c)
    for (int y = 0; y < ph; ++y) {
      int sy = std::min(y, img.h - 1);
      for (int x = 0; x < pw; ++x)
        out[(size_t(c) * ph + y) * pw + x] =
            img.data[(size_t(c) * img.h + sy) * img.w + std::min(x, img.w - 1)];
    }
  return out;
}

Validator::Validator(Context& ctx, const net::ModelConfig& cfg,
                     std::shared_ptr<const data::Dataset> ds, float alpha1, float alpha2)
    : ctx_(ctx), cfg_(cfg), ds_(std::move(ds)), a1_(alpha1), a2_(alpha2) {}

void Validator::build(int h, int w, bool refine) {
  int ph = (h + 63) / 64 * 64, pw = (w + 63) / 64 * 64;
  if (g_ && ph == gh_ && pw == gw_ && refine == grefine_) return;
  g_ = std::make_unique<Graph>(ctx_);
  net::OccInpFlow model(cfg_);
  Value images = g_->input("in.images", {2, 3, ph, pw});
  model.declare(*g_);
  net::ModelOutputs out = model.forward(*g_, images, {refine, a1_, a2_});
  g_->keep(out.flow, "flow");
  g_->compile();
  gh_ = ph;
  gw_ = pw;
  ++generation_;
  grefine_ = refine;
}

data::FlowField Validator::predict(const data::Image& a, const data::Image& b) {
  std::vector<float> in = pad_replicate(a, gh_, gw_), in2 = pad_replicate(b, gh_, gw_);
  in.insert(in.end(), in2.begin(), in2.end());
  g_->upload("in.images", in);
  g_->run();
  std::vector<float> f = g_->read("flow");
  data::FlowField out;
  out.w = a.w;
  out.h = a.h;
  out.data.resize(size_t(2) * a.h * a.w);
  out.valid.assign(size_t(a.h) * a.w, 1);
  for (int c = 0; c < 2; ++c)
    for (int y = 0; y < a.h; ++y)
      for (int x = 0; x < a.w; ++x)
        out.data[(size_t(c) * a.h + y) * a.w + x] = f[(size_t(c) * gh_ + y) * gw_ + x];
  return out;
}

ValidationResult Validator::run(Graph& trained, bool refine) {
  auto t0 = std::chrono::steady_clock::now();
  data::MetricsAccumulator acc, zero;
  ValidationResult r;
  int64_t weights_in = -1;  // the graph generation whose weights were copied from `trained`
  for (size_t i = 0; i < ds_->size(); ++i) {
    data::Sample s = ds_->get(i);
    if (!s.flow) continue;
    build(s.img1.h, s.img1.w, refine);
    if (weights_in != generation_) {  // new run or a rebuilt graph: copy the current weights
      for (const auto& p : trained.parameters())
        upload(ctx_, g_->parameter_named(p.name).data, download(ctx_, p.data));
      weights_in = generation_;
    }
    data::FlowField est = predict(s.img1, s.img2);
    const data::Mask* occ = s.occ ? &*s.occ : nullptr;
    acc.add(est, *s.flow, occ);
    data::FlowField z = est;
    std::fill(z.data.begin(), z.data.end(), 0.0f);
    zero.add(z, *s.flow, occ);
    ++r.pairs;
  }
  r.metrics = acc.result();
  r.zero = zero.result();
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return r;
}

}  // namespace occ::train
