#include "net/config.h"

#include <fmt/format.h>

#include "net/json_read.h"

namespace occ::net {

ModelConfig ModelConfig::preset_named(const std::string& name) {
  ModelConfig c;
  c.preset = name;
  c.nc = 32;
  c.search_radius = 4;
  c.context_dilations = {1, 2, 4, 8, 16, 1};
  if (name == "paper") {
    c.pyramid_channels = {16, 32, 64, 96, 128, 196};
    c.estimator_widths = {128, 128, 96, 64, 32};
    c.context_widths = {128, 128, 128, 96, 64, 32};
    c.appflow_encoder = {32, 64};
    c.appflow_estimator = {128, 128, 96, 64, 32};
    c.appflow_context = {128, 128, 128, 96, 64, 32};
    c.final_refine = true;
    c.corr_normalize = ModelConfig::CorrNormalize::kMoments;
  } else if (name == "lite") {
    c.pyramid_channels = {16, 32, 48, 64, 96, 128};
    c.estimator_widths = {64, 64, 48, 32, 16};
    c.context_widths = {64, 64, 64, 48, 32, 16};
    c.appflow_encoder = {16, 32};
    c.appflow_estimator = {32, 32, 24, 16, 8};
    c.appflow_context = {32, 32, 32, 24, 16, 8};
    c.final_refine = false;
    c.corr_normalize = ModelConfig::CorrNormalize::kMoments;
  } else {
    throw ConfigError(fmt::format("unknown preset '{}' (known: paper, lite)", name));
  }
  return c;
}

std::vector<std::string> ModelConfig::preset_names() {
  return {"paper", "lite"};
}

int ModelConfig::estimator_out() const {
  int c = estimator_in();
  for (int w : estimator_widths) c += w;
  return c;
}

namespace {

template <class T>
void take(const nlohmann::json& j, const char* key, T& out) {
  if (!j.contains(key)) return;
  if (!json_read(j.at(key), out))
    throw ConfigError(fmt::format("model config field '{}' must be {}, is {}", key,
                                  JsonKind<T>::name(), j.at(key).dump()));
}

void check_list(const std::vector<int>& v, size_t n, const char* field) {
  if (v.size() != n)
    throw ConfigError(
        fmt::format("model config field '{}' needs {} values, has {}", field, n, v.size()));
  for (int x : v)
    if (x <= 0 || x > 4096)
      throw ConfigError(fmt::format("model config field '{}' has an invalid width {}", field, x));
}

}  // namespace

ModelConfig ModelConfig::from_json(const nlohmann::json& j) {
  if (!j.is_object()) throw ConfigError("model config is not a JSON object");
  static const char* known[] = {"preset",
                                "pyramid_channels",
                                "nc",
                                "search_radius",
                                "estimator_widths",
                                "context_widths",
                                "context_dilations",
                                "appflow_encoder",
                                "appflow_reduce",
                                "appflow_estimator",
                                "appflow_context",
                                "final_refine",
                                "corr_normalize"};
  for (auto it = j.begin(); it != j.end(); ++it) {
    bool ok = false;
    for (const char* k : known) ok = ok || it.key() == k;
    if (!ok) throw ConfigError(fmt::format("unknown model config field '{}'", it.key()));
  }
  std::string base = "paper";
  take(j, "preset", base);
  ModelConfig c = preset_named(base == "custom" ? "paper" : base);
  c.preset = base;
  take(j, "pyramid_channels", c.pyramid_channels);
  take(j, "nc", c.nc);
  take(j, "search_radius", c.search_radius);
  take(j, "estimator_widths", c.estimator_widths);
  take(j, "context_widths", c.context_widths);
  take(j, "context_dilations", c.context_dilations);
  take(j, "appflow_encoder", c.appflow_encoder);
  take(j, "appflow_estimator", c.appflow_estimator);
  take(j, "appflow_context", c.appflow_context);
  take(j, "final_refine", c.final_refine);
  if (j.contains("corr_normalize")) {
    const nlohmann::json& v = j.at("corr_normalize");
    if (v == "moments")
      c.corr_normalize = CorrNormalize::kMoments;
    else if (v == "none")
      c.corr_normalize = CorrNormalize::kNone;
    else
      throw ConfigError(fmt::format(
          "model config field 'corr_normalize' must be \"moments\" or \"none\", is {}", v.dump()));
  }
  if (j.contains("appflow_reduce") && j["appflow_reduce"] != 32)
    throw ConfigError(
        "model config field 'appflow_reduce' must be 32 (SPEC §2.4: g = conv(1, 32))");
  // A config that differs from its named preset is a custom one.
  if (base != "custom") {
    ModelConfig p = preset_named(base);
    if (p.to_json() != c.to_json()) c.preset = "custom";
  }
  c.validate();
  return c;
}

nlohmann::json ModelConfig::to_json() const {
  return {{"pyramid_channels", pyramid_channels},
          {"nc", nc},
          {"search_radius", search_radius},
          {"estimator_widths", estimator_widths},
          {"context_widths", context_widths},
          {"context_dilations", context_dilations},
          {"appflow_encoder", appflow_encoder},
          {"appflow_reduce", 32},
          {"appflow_estimator", appflow_estimator},
          {"appflow_context", appflow_context},
          {"final_refine", final_refine},
          {"corr_normalize", corr_normalize_name(corr_normalize)}};
}

const char* ModelConfig::corr_normalize_name(CorrNormalize v) {
  return v == CorrNormalize::kMoments ? "moments" : "none";
}

ModelConfig ModelConfig::from_stored_json(const nlohmann::json& j, bool* defaulted) {
  const bool missing = j.is_object() && !j.contains("corr_normalize");
  if (defaulted) *defaulted = missing;
  if (!missing) return from_json(j);
  nlohmann::json k = j;
  k["corr_normalize"] = "none";
  return from_json(k);
}

void ModelConfig::validate() const {
  check_list(pyramid_channels, 6, "pyramid_channels");
  check_list(estimator_widths, 5, "estimator_widths");
  check_list(context_widths, 6, "context_widths");
  check_list(context_dilations, 6, "context_dilations");
  check_list(appflow_encoder, 2, "appflow_encoder");
  check_list(appflow_estimator, 5, "appflow_estimator");
  check_list(appflow_context, 6, "appflow_context");
  if (nc <= 0 || nc > 4096)
    throw ConfigError(fmt::format("model config field 'nc' is invalid: {}", nc));
  if (search_radius < 0 || search_radius > 8)
    throw ConfigError(
        fmt::format("model config field 'search_radius' must be 0..8, is {}", search_radius));
  for (int d : context_dilations)
    if (d > 16)
      throw ConfigError(fmt::format("model config field 'context_dilations': {} > 16", d));
}

}  // namespace occ::net
