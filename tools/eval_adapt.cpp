#include "tools/eval_adapt.h"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <nlohmann/json.hpp>
#include <sstream>

#include "tools/arg_parse.h"
#include "tools/flow_tools.h"
#include "train/signals.h"

namespace occ::tools {
namespace {}  // namespace

std::vector<int> parse_adapt_counts(const std::string& s) {
  std::vector<int> out;
  std::stringstream ss(s);
  for (std::string part; std::getline(ss, part, ',');) {
    int64_t v = -1;
    if (!parse_int(part, v) || v < 0 || v > 1000000)
      throw std::invalid_argument(fmt::format(
          "--adapt '{}': '{}' is not a step count 0..1000000 (give N or N1,N2,...)", s, part));
    out.push_back(int(v));
  }
  if (out.empty()) throw std::invalid_argument("--adapt: give N or N1,N2,...");
  std::sort(out.begin(), out.end());
  out.erase(std::unique(out.begin(), out.end()), out.end());
  return out;
}

AdaptedFlows::AdaptedFlows(Context& ctx, std::string model_path, std::vector<int> counts,
                           AdaptFlags flags, const net::PredictorOptions& po,
                           const std::string& log)
    : ctx_(ctx), model_(std::move(model_path)), counts_(std::move(counts)), flags_(flags), po_(po) {
  if (!log.empty()) {
    log_ = std::make_unique<std::ofstream>(log);
    if (!*log_) throw std::invalid_argument(log + ": cannot open the adaptation log for writing");
  }
  flags_.steps = counts_.back();
  flags_.quiet = true;
  if (flags_.steps > 0 && counts_.size() > 1 && adapt_config(flags_).lr_schedule != "constant")
    throw std::invalid_argument(
        "eval --adapt with several step counts needs the constant learning rate (a schedule "
        "depends on N, so the counts would not be prefixes of one run)");
}

const AdaptedFlows::Snapshot& AdaptedFlows::at(const std::string& pair, int k) const {
  return done_.at(pair).at(k);
}

data::FlowField AdaptedFlows::flow(const data::Sample& s, int k) {
  if (!done_.count(s.name)) adapt(s);
  return at(s.name, k).flow;
}

void AdaptedFlows::adapt(const data::Sample& s) {
  using Clock = std::chrono::steady_clock;
  std::map<int, Snapshot>& out = done_[s.name];
  net::PredictorOptions po = po_;
  auto predict = [&](net::FlowPredictor& pred) {
    net::FlowPrediction p = pred.predict(view(s.img1), view(s.img2));
    return to_flow(p.w, p.h, p.flow);
  };
  const auto t0 = Clock::now();
  if (counts_.front() == 0) {
    net::FlowPredictor pred(ctx_, model_, po);
    Snapshot snap;
    snap.flow = predict(pred);
    snap.seconds = std::chrono::duration<double>(Clock::now() - t0).count();
    out[0] = std::move(snap);
  }
  if (counts_.back() == 0) return;
  const train::AdaptConfig cfg = adapt_config(flags_);
  train::install_stop_handlers();
  train::Adapter adapter(ctx_, read_safetensors(model_), model_, data::frames_only(s), cfg);
  if (done_.size() == 1)  // the first pair: every pair adapts with the same weights
    fmt::print(stderr, "eval: adapting each pair alone, with {}\n",
               adapt_weights_line(cfg, adapter));
  if (!po.refine) po.refine = adapter.refine();
  net::FlowPredictor pred(ctx_, model_, po);
  double predicting = 0;  // time spent on snapshots, kept out of the adaptation's
  const auto t1 = Clock::now();
  auto take = [&](int k, int steps) {
    const auto tp = Clock::now();
    pred.use_weights_of(adapter.graph());
    Snapshot snap;
    snap.flow = predict(pred);
    const double dt = std::chrono::duration<double>(Clock::now() - tp).count();
    snap.seconds = std::chrono::duration<double>(tp - t1).count() - predicting + dt;
    snap.steps = steps;
    predicting += dt;
    out[k] = std::move(snap);
  };
  train::AdaptOptions opt;
  opt.on_step = [&](int k, const train::StepResult& r) {
    if (log_)
      *log_ << nlohmann::json{{"pair", s.name},   {"step", k},          {"loss", r.total},
                              {"photo", r.photo}, {"census", r.census}, {"smooth", r.smooth}}
                   .dump()
            << "\n";
    if (std::binary_search(counts_.begin(), counts_.end(), k)) take(k, k);
  };
  const train::AdaptResult r = adapter.run(opt);
  if (r.interrupted) throw std::runtime_error("eval: stopped by a signal during adaptation");
  for (int k : counts_)
    if (k > 0 && !out.count(k)) take(k, r.steps);  // an early stop before k
}

}  // namespace occ::tools
