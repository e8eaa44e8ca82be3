#pragma once
// The evaluation loop behind `occflow eval` (docs/INFERENCE.md): any flow estimator over a
// labelled dataset, SPEC §7 metrics per pair and over the whole set (pixel-weighted, as
// the benchmarks' devkits sum over pixels), the zero-flow baseline beside, wall time per
// pair; Markdown and JSON reports. Independent of the engine: the network enters as a
// callback.
#include <cstddef>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "data/dataset.h"
#include "data/metrics.h"

namespace occ::data {

// Frame 1 -> frame 2 flow for a sample, the size of its frames.
using FlowEstimator = std::function<FlowField(const Sample&)>;

struct PairEvaluation {
  std::string name;
  FlowMetrics metrics;  // of the estimate
  FlowMetrics zero;     // of V = 0 on the same pixels
  double seconds = 0;   // wall time of the estimator alone (no file reading)
};

struct Evaluation {
  std::string dataset, method;
  bool kitti = false;  // Fl-all is reported (KITTI 2012 / 2015)
  std::vector<PairEvaluation> pairs;
  FlowMetrics overall, overall_zero;     // summed over the pixels of every pair
  double seconds = 0;                    // mean per pair
  std::vector<std::string> empty_pairs;  // pairs without one valid ground-truth pixel
};

// True for kitti2012 / kitti2015 (the datasets whose benchmark reports Fl-all).
bool reports_fl_all(const std::string& dataset_kind);

// Runs `estimate` on the first max_pairs pairs (0: all). Throws DataError when the dataset
// or a sample has no ground truth, no pair has a valid ground-truth pixel, or an estimate's
// size differs from the ground truth's. A pair without valid pixels is listed in
// empty_pairs and has null metrics.
// progress(done, total) is called after each pair when given.
Evaluation evaluate_dataset(const Dataset& ds, const std::string& dataset_kind,
                            const std::string& method, const FlowEstimator& estimate,
                            size_t max_pairs = 0,
                            const std::function<void(size_t, size_t)>& progress = {});

// {"dataset", "method", "pairs": [{"name", "epe", "epe_noc", "epe_occ", "epe_oof",
// "epe_occ_in", "fl_all", "zero_epe", "valid_pixels", "occ_pixels", "oof_pixels",
// "seconds"}], "overall": {the same fields but "name"}}. occ_pixels / oof_pixels count the
// valid pixels of those classes (null without the mask). epe_noc / epe_occ are null where the
// dataset has no occlusion mask (or the mask leaves that class empty), epe_oof / epe_occ_in where
// it has no out-of-frame mask (synth and layered sets have one), fl_all is null unless the dataset
// is KITTI; every EPE is null over 0 valid pixels.
nlohmann::json evaluation_json(const Evaluation& e);
// A Markdown table: one row per pair and the overall row.
std::string evaluation_markdown(const Evaluation& e);
// One row per method (overall figures), for several evaluations on one dataset.
std::string comparison_markdown(const std::vector<Evaluation>& evals);

}  // namespace occ::data
