#pragma once
// The model configuration: every width of SPEC §2.5, the presets `paper` and `lite`, JSON
// in and out (field names as in docs/BENCH.md's schema, shared with the PyTorch side).
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <vector>

namespace occ::net {

class ConfigError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct ModelConfig {
  std::string preset = "custom";
  std::vector<int> pyramid_channels;   // 6 levels, 1/2 ... 1/64
  int nc = 32;                         // channels of F' (the per-level 1x1 reduce)
  int search_radius = 4;               // correlation: (2r+1)^2 channels
  std::vector<int> estimator_widths;   // dense block, 5 convs
  std::vector<int> context_widths;     // 6 dilated convs
  std::vector<int> context_dilations;  // 6 dilations
  std::vector<int> appflow_encoder;    // 2 widths: scale 1, scale 1/2
  std::vector<int> appflow_estimator;  // dense block, 5 convs
  std::vector<int> appflow_context;    // 6 dilated convs (same dilations)
  bool final_refine = false;
  // SPEC §2.2 step 3: the features' normalisation before the correlation. Both presets use
  // kMoments; a stored config without the field means kNone (ModelConfig::from_stored_json).
  enum class CorrNormalize { kNone, kMoments };
  CorrNormalize corr_normalize = CorrNormalize::kMoments;

  static ModelConfig preset_named(const std::string& name);  // "paper" | "lite"
  static std::vector<std::string> preset_names();
  static ModelConfig from_json(const nlohmann::json& j);  // missing fields: from "preset" or paper
  // A config stored in a checkpoint or dump: as from_json, except that a missing
  // `corr_normalize` means `none` (files written before the field existed); `*defaulted`
  // tells the caller so it can say so.
  static ModelConfig from_stored_json(const nlohmann::json& j, bool* defaulted = nullptr);
  static const char* corr_normalize_name(CorrNormalize v);
  nlohmann::json to_json() const;
  void validate() const;  // throws ConfigError naming the field

  int corr_channels() const { return (2 * search_radius + 1) * (2 * search_radius + 1); }
  int estimator_in() const { return corr_channels() + nc + 2; }
  int estimator_out() const;  // estimator_in + sum(estimator_widths)
  int appflow_in() const { return nc + 3 + 1; }
  int appflow_estimator_in() const { return 32 + 2; }  // g (32) + A_prev
};

}  // namespace occ::net
