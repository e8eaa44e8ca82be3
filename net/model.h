#pragma once
// The OccInpFlow network (SPEC §2) built into a Graph: feature pyramid, the decoding loop
// over 5 levels with one shared estimator and context network, the occlusion-inpainting
// refinement block with AppFlowNet-Lite, up4 and the optional final refinement. Both
// directions run as one batch of 2N: samples [0, N) are forward (F_a = F1), [N, 2N)
// backward (F_a = F2). One graph segment per decoded level.
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "engine/graph/graph.h"
#include "net/config.h"
#include "net/layout.h"

namespace occ::nn {
class DenseInput;
}

namespace occ::net {

struct LevelOutputs {
  int level = 0;  // decoded level i (0 = 1/64), or 5 for the final full-resolution block
  int h = 0, w = 0;
  Value U, V;    // initial and refined flow, 2N x 2 x h x w
  Value M, A;    // occlusion mask (2N x 1) and appearance flow (2N x 2); refine only
  Value fprime;  // F' (2N x Nc)
};

struct ModelOutputs {
  Value flow;                        // 2N x 2 x H x W: [V_f; V_b] (N x 2: V_f, forward_only)
  std::vector<LevelOutputs> levels;  // decoded levels, then the final block if it ran
};

struct ModelOptions {
  bool refine = true;  // the refinement blocks (stage 1 trains without them)
  float alpha1 = 0.05f, alpha2 = 0.5f;
  // Decode the forward direction alone: the pyramid still sees all 2N images, the levels
  // and the outputs hold N samples (V_f only), with the same values as the first N of
  // both directions. For inference without refinement (whose masks need V_b).
  bool forward_only = false;
};

class OccInpFlow {
 public:
  explicit OccInpFlow(ModelConfig cfg) : cfg_(std::move(cfg)) { cfg_.validate(); }
  const ModelConfig& config() const { return cfg_; }

  // Declares every parameter (SPEC §8 names, OIHW weights, [C] biases) in g.
  void declare(Graph& g);
  // images: 2N x 3 x H x W = [I1; I2], H and W multiples of 64.
  ModelOutputs forward(Graph& g, Value images, const ModelOptions& opt);

  // Kaiming-normal weights (fan-in, LReLU slope 0.1), zero biases, from a seed: one seed
  // gives one network. Keyed by parameter name.
  std::map<std::string, std::vector<float>> initial_parameters(uint64_t seed) const;
  // flow_head_scale multiplies the flow-predicting convs (`*.predict`) after SPEC §2.5's
  // draw: 1 keeps SPEC; below 1 the untrained network starts nearer zero flow
  // (TrainConfig::flow_head_init_scale, docs/TRAINING.md).
  void initialize(Graph& g, uint64_t seed, float flow_head_scale = 1.0f) const;

 private:
  struct ConvParams {
    Value w, b;
    ConvSpec spec;
  };
  const ConvParams& conv_params(const std::string& name) const;
  Value conv(Graph& g, const std::string& name, Value x, Value into = {});
  // The conv `name` of the first c channels of a dense block's input.
  Value conv(const std::string& name, nn::DenseInput& dense, int c, Value into = {});
  Value dense_and_context(Graph& g, Value X, int c0, Value prev, const std::string& prefix,
                          const std::vector<int>& widths, const std::vector<int>& ctx_widths);
  Value appflow(Graph& g, Value x);
  Value appflow_decoder(Graph& g, Value a, const std::string& reduce, Value a_prev);
  LevelOutputs refine(Graph& g, Value U, Value fprime, Value image, const ModelOptions& opt,
                      int level);

  ModelConfig cfg_;
  std::map<std::string, ConvParams> convs_;
};

}  // namespace occ::net
