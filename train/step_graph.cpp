#include "train/step_graph.h"

#include <fmt/format.h>

#include <cmath>

#include "engine/runtime/transfer.h"

namespace occ::train {
namespace {

// [a; b] as one 2N batch (each a contiguous n x ... block).
std::vector<float> cat(const std::vector<float>& a, const std::vector<float>& b) {
  std::vector<float> v;
  v.reserve(a.size() + b.size());
  v.insert(v.end(), a.begin(), a.end());
  v.insert(v.end(), b.begin(), b.end());
  return v;
}

}  // namespace

StepGraph::StepGraph(Context& ctx, const TrainConfig& cfg, const StageConfig& stage, int raw_h,
                     int raw_w, dist::Communicator* comm)
    : cfg_(cfg),
      stage_(stage),
      own_comm_(comm ? nullptr : dist::make_single_process()),
      comm_(comm ? *comm : *own_comm_),
      model_(cfg.model),
      g_(std::make_unique<Graph>(ctx)) {
  if (cfg.batch % comm_.size() != 0)
    throw std::runtime_error(fmt::format("the batch of {} does not split evenly over {} ranks",
                                         cfg.batch, comm_.size()));
  n_ = cfg.batch / comm_.size();
  h_ = cfg.crop_h;
  w_ = cfg.crop_w;
  rh_ = raw_h;
  rw_ = raw_w;
  Graph& g = *g_;
  const int N2 = 2 * n_;
  Value images = g.input("in.images", {N2, 3, h_, w_});
  loss::LossInputs li;
  li.first = g.input("in.first", {N2, 3, h_, w_});
  li.second = g.input("in.second", {N2, 3, h_, w_});
  li.raw_second = g.input("in.raw_second", {N2, 3, rh_, rw_});
  li.p0 = g.input("in.p0", {N2, 2, 1, 1});
  model_.declare(g);
  net::ModelOptions mo{stage.refine, cfg.alpha1, cfg.alpha2};
  net::ModelOutputs out = model_.forward(g, images, mo);
  loss::Switches sw{stage.bdw, stage.exclude_occlusion, stage.inpainting};
  loss::LossTerms t = loss::unsupervised_loss(g, out, li, sw, stage.lambdas, cfg.alpha1, cfg.alpha2,
                                              1.0f / float(comm_.size()));
  g.keep(out.flow, "flow");
  g.keep(t.occ, "occ");
  g.keep(t.photo, "loss.photo");
  g.keep(t.census, "loss.census");
  g.keep(t.smooth, "loss.smooth");
  g.keep(t.total, "loss.total");
  if (t.in_frame.valid()) {
    g.keep(t.in_frame, "loss.in_frame");
    has_in_frame_ = true;
    sums_.in_frame = "loss.in_frame";
  }
  for (size_t i = 0; i < t.norms.size(); ++i) {
    sums_.norms.push_back(fmt::format("loss.norm.{}", i));
    g.keep(t.norms[i], sums_.norms.back());
  }
  sums_.smooth = "loss.smooth";
  if (t.inpaint.valid()) {
    g.keep(t.inpaint, "loss.inpaint");
    has_inpaint_ = true;
  }
  sums_.multiscale_from = t.multiscale_norms_from;
  if (t.multiscale.valid()) {
    g.keep(t.multiscale, "loss.multiscale");
    has_multiscale_ = true;
  }
  g.backward(t.total);
  g.set_optimizer({0.9f, 0.999f, 1e-8f, cfg.weight_decay});
  g.compile();
}

void StepGraph::upload(const data::TrainBatch& b) {
  if (b.n != n_ || b.h != h_ || b.w != w_ || b.rh != rh_ || b.rw != rw_)
    throw std::runtime_error(fmt::format(
        "training batch {}x{}x{} (raw {}x{}) does not match the graph {}x{}x{} (raw {}x{})", b.n,
        b.h, b.w, b.rh, b.rw, n_, h_, w_, rh_, rw_));
  g_->upload("in.images", cat(b.img1, b.img2));
  g_->upload("in.first", cat(b.crop1, b.crop2));
  g_->upload("in.second", cat(b.crop2, b.crop1));
  g_->upload("in.raw_second", cat(b.raw2, b.raw1));
  g_->upload("in.p0", cat(b.p0, b.p0));
}

StepResult StepGraph::run(float lr) {
  g_->set_learning_rate(lr);
  if (comm_.distributed()) return run_distributed();
  g_->run();
  StepResult r;
  r.photo = g_->read("loss.photo")[0];
  r.census = g_->read("loss.census")[0];
  r.smooth = g_->read("loss.smooth")[0];
  r.inpaint = has_inpaint_ ? g_->read("loss.inpaint")[0] : 0.0f;
  r.multiscale = has_multiscale_ ? g_->read("loss.multiscale")[0] : 0.0f;
  r.total = g_->read("loss.total")[0];
  if (has_in_frame_) r.out_of_frame = 1.0f - g_->read("loss.in_frame")[0];
  r.finite = g_->last_step_finite() && std::isfinite(r.total);
  r.grad_norm = g_->last_grad_norm();
  return r;
}

StepResult StepGraph::run_distributed() {
  const dist::Traffic before = comm_.traffic();
  g_->run_forward();
  GlobalLoss l = exchange_batch_sums(comm_, *g_, sums_, stage_.lambdas);
  g_->run_backward();
  Context& ctx = g_->context();
  const Tensor grads = g_->all_grads();
  host_grads_.resize(size_t(grads.numel()));
  download(ctx, grads, host_grads_.data());
  comm_.sum_in_rank_order(host_grads_);
  occ::upload(ctx, grads, host_grads_.data());
  g_->run_update();
  StepResult r;
  r.photo = float(l.photo);
  r.census = float(l.census);
  r.smooth = float(l.smooth);
  r.inpaint = float(l.inpaint);
  r.multiscale = float(l.multiscale);
  r.total = float(l.total);
  if (has_in_frame_) r.out_of_frame = float(1.0 - l.in_frame);
  r.finite = g_->last_step_finite() && std::isfinite(r.total);
  r.grad_norm = g_->last_grad_norm();
  r.comm_ms = 1e3 * (comm_.traffic().seconds - before.seconds);
  r.comm_bytes = comm_.traffic().bytes - before.bytes;
  return r;
}

void broadcast_training_state(dist::Communicator& comm, Graph& g) {
  if (!comm.distributed()) return;
  Context& ctx = g.context();
  for (const auto& p : g.parameters())
    for (const Tensor* t : {&p.data, &p.m, &p.v}) {
      if (!t->defined()) continue;
      std::vector<float> v =
          comm.is_root() ? download(ctx, *t) : std::vector<float>(size_t(t->numel()));
      dist::broadcast_vector(comm, v);
      if (!comm.is_root()) occ::upload(ctx, *t, v);
    }
  uint64_t step = g.adam_step();
  comm.broadcast(&step, sizeof step);
  g.set_adam_step(step);
}

void copy_training_state(Graph& from, Graph& to) {
  Context& ctx = from.context();
  for (const auto& p : from.parameters()) {
    auto& q = to.parameter_named(p.name);
    upload(ctx, q.data, download(ctx, p.data));
    if (p.m.defined() && q.m.defined()) {
      upload(ctx, q.m, download(ctx, p.m));
      upload(ctx, q.v, download(ctx, p.v));
    }
  }
  to.set_adam_step(from.adam_step());
}

}  // namespace occ::train
