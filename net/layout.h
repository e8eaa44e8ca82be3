#pragma once
// Every convolution of the model with its SPEC §8 parameter name, shapes and where it
// runs; parameter counts per module and the forward cost at a given input size.
#include <cstdint>
#include <string>
#include <vector>

#include "net/config.h"

namespace occ::net {

struct ConvSpec {
  std::string name;    // e.g. "estimator.3" (parameters: name + ".weight", name + ".bias")
  std::string module;  // pyramid | reduce | estimator | context | appflow
  int cin, cout, k, stride, dilation;
  bool lrelu;
  int64_t params() const { return int64_t(cout) * cin * k * k + cout; }
};

std::vector<ConvSpec> conv_specs(const ModelConfig& c);

struct ModuleCount {
  std::string module;
  int64_t params;
};
// pyramid, reduce, estimator, context, appflow (in this order).
std::vector<ModuleCount> parameter_counts(const ModelConfig& c);
int64_t total_parameters(const ModelConfig& c);

struct CostOptions {
  bool refine = true;  // refinement blocks (AppFlowNet-Lite) on
};
// Forward cost (multiply-add = 2 FLOP) of one image pair, both directions, at h x w
// (padded up to a multiple of 64 first), convolutions and correlation.
double forward_gflop(const ModelConfig& c, int h, int w, const CostOptions& opt = {});

}  // namespace occ::net
