#include "data/evaluation.h"

#include <fmt/format.h>

#include <chrono>

namespace occ::data {
namespace {

nlohmann::json num_or_null(bool present, double v) {
  return present ? nlohmann::json(v) : nlohmann::json(nullptr);
}

nlohmann::json fields(const FlowMetrics& m, const FlowMetrics& zero, double seconds, bool kitti) {
  // Over no valid pixel (an all-NaN ground truth, say) there is no EPE: null, never a
  // perfect-looking 0.
  nlohmann::json j;
  j["epe"] = num_or_null(m.n_valid > 0, m.epe);
  j["epe_noc"] = num_or_null(m.has_occ && m.n_noc > 0, m.epe_noc);
  j["epe_occ"] = num_or_null(m.has_occ && m.n_occ > 0, m.epe_occ);
  j["epe_oof"] = num_or_null(m.has_oof && m.n_oof > 0, m.epe_oof);
  j["epe_occ_in"] = num_or_null(m.has_occ && m.has_oof && m.n_occ_in > 0, m.epe_occ_in);
  j["fl_all"] = num_or_null(kitti && m.n_valid > 0, m.fl_all);
  j["zero_epe"] = num_or_null(zero.n_valid > 0, zero.epe);
  j["valid_pixels"] = m.n_valid;
  // How many pixels each class holds: what a class's EPE stands on.
  j["occ_pixels"] = m.has_occ ? nlohmann::json(m.n_occ) : nlohmann::json(nullptr);
  j["oof_pixels"] = m.has_oof ? nlohmann::json(m.n_oof) : nlohmann::json(nullptr);
  j["seconds"] = seconds;
  return j;
}

std::string cell(const nlohmann::json& v, int decimals) {
  if (v.is_null()) return "-";
  return fmt::format("{:.{}f}", v.get<double>(), decimals);
}

std::string row(const std::string& name, const nlohmann::json& j) {
  return fmt::format("| {} | {} | {} | {} | {} | {} | {} | {} |\n", name, cell(j["epe"], 4),
                     cell(j["epe_noc"], 4), cell(j["epe_occ"], 4), cell(j["epe_oof"], 4),
                     cell(j["fl_all"], 2), cell(j["zero_epe"], 4), cell(j["seconds"], 3));
}

const char* kHeader =
    "| {} | EPE | EPE noc | EPE occ | EPE oof | Fl-all % | zero-flow EPE | s/pair |\n"
    "|---|---:|---:|---:|---:|---:|---:|---:|\n";

}  // namespace

bool reports_fl_all(const std::string& kind) {
  return kind == "kitti2012" || kind == "kitti2015";
}

Evaluation evaluate_dataset(const Dataset& ds, const std::string& kind, const std::string& method,
                            const FlowEstimator& estimate, size_t max_pairs,
                            const std::function<void(size_t, size_t)>& progress) {
  if (!ds.has_ground_truth())
    throw DataError(fmt::format("dataset {} has no ground-truth flow to evaluate against", kind));
  Evaluation e;
  e.dataset = kind;
  e.method = method;
  e.kitti = reports_fl_all(kind);
  const size_t n = max_pairs ? std::min(max_pairs, ds.size()) : ds.size();
  MetricsAccumulator all, zero_all;
  double total_s = 0;
  for (size_t i = 0; i < n; ++i) {
    Sample s = ds.get(i);
    if (!s.flow) throw DataError(fmt::format("{}: pair {} has no ground-truth flow", kind, s.name));
    const FlowField& gt = *s.flow;
    const Mask* occ = s.occ ? &*s.occ : nullptr;
    const Mask* oof = s.oof ? &*s.oof : nullptr;
    auto t0 = std::chrono::steady_clock::now();
    FlowField est = estimate(s);
    double sec = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (est.w != gt.w || est.h != gt.h)
      throw DataError(fmt::format("{}: {} gave a {}x{} flow for the {}x{} pair {}", kind, method,
                                  est.w, est.h, gt.w, gt.h, s.name));
    PairEvaluation p;
    p.name = s.name;
    p.metrics = evaluate_flow(est, gt, occ, oof);
    p.zero = zero_flow_metrics(gt, occ, oof);
    p.seconds = sec;
    if (p.metrics.n_valid == 0) e.empty_pairs.push_back(s.name);
    all.add(est, gt, occ, oof);
    zero_all.add(FlowField(gt.w, gt.h), gt, occ, oof);
    total_s += sec;
    e.pairs.push_back(std::move(p));
    if (progress) progress(i + 1, n);
  }
  e.overall = all.result();
  e.overall_zero = zero_all.result();
  if (n > 0 && e.overall.n_valid == 0)
    throw DataError(fmt::format(
        "{}: no pair has a valid ground-truth pixel (all {} flows are invalid or non-finite); "
        "there is nothing to measure",
        kind, n));
  e.seconds = n ? total_s / double(n) : 0.0;
  return e;
}

nlohmann::json evaluation_json(const Evaluation& e) {
  nlohmann::json j;
  j["dataset"] = e.dataset;
  j["method"] = e.method;
  j["pairs"] = nlohmann::json::array();
  for (const auto& p : e.pairs) {
    nlohmann::json r = fields(p.metrics, p.zero, p.seconds, e.kitti);
    r["name"] = p.name;
    j["pairs"].push_back(std::move(r));
  }
  j["overall"] = fields(e.overall, e.overall_zero, e.seconds, e.kitti);
  return j;
}

std::string evaluation_markdown(const Evaluation& e) {
  std::string s = fmt::format("### {} on {} ({} pair{})\n\n", e.method, e.dataset, e.pairs.size(),
                              e.pairs.size() == 1 ? "" : "s");
  s += fmt::format(fmt::runtime(kHeader), "pair");
  nlohmann::json j = evaluation_json(e);
  for (const auto& p : j["pairs"]) s += row(p["name"].get<std::string>(), p);
  s += row("**overall**", j["overall"]);
  return s;
}

std::string comparison_markdown(const std::vector<Evaluation>& evals) {
  if (evals.empty()) return "";
  std::string s = fmt::format("### overall on {} ({} pair{})\n\n", evals[0].dataset,
                              evals[0].pairs.size(), evals[0].pairs.size() == 1 ? "" : "s");
  s += fmt::format(fmt::runtime(kHeader), "method");
  for (const auto& e : evals) s += row(e.method, evaluation_json(e)["overall"]);
  return s;
}

}  // namespace occ::data
