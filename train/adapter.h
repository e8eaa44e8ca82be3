#pragma once
// Test-time adaptation (docs/INFERENCE.md): unsupervised steps of SPEC's losses on the
// frames to be predicted, from a trained model, before predicting them. One stage's step
// graph (train/step_graph.h) on a loader over the user's pairs, with the recipe of
// AdaptConfig: the whole frame as the crop where it fits, an early stop once the loss
// stops falling, a stop on SIGINT / SIGTERM and on a non-finite step. The adapted weights
// live in graph(), which a net::FlowPredictor reads with use_weights_of().
#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "data/dataset.h"
#include "data/loader.h"
#include "engine/io/safetensors.h"
#include "engine/runtime/context.h"
#include "net/model_checkpoint.h"
#include "train/adapt_config.h"
#include "train/step_graph.h"

namespace occ::train {

// A non-finite step (loss or gradient) ended the adaptation.
class AdaptDiverged : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct AdaptOptions {
  // Called after every step with its 1-based index and result (tests, figures).
  std::function<void(int, const StepResult&)> on_step;
  // Test hook of the bad-input catalogue: step K (1-based) reads as non-finite (-1: never).
  int inject_nonfinite_at = -1;
};

struct AdaptResult {
  int steps = 0;  // steps run
  bool early_stopped = false;
  bool interrupted = false;  // SIGINT / SIGTERM: the weights are those of the last step
  int signal = 0;
  // Means of the first and the last early-stop window of steps (halves of a shorter run).
  float first_loss = 0, last_loss = 0;
  // Means over every finite step (at lr 0: the model's own losses on the pairs).
  double mean_loss = 0, mean_photo = 0, mean_census = 0;
  double seconds = 0;  // graph build + steps
  AdaptCrop crop;
};

class Adapter {
 public:
  // model: the trained weights (a checkpoint or model file, read by the caller); pairs:
  // the frames to adapt on (at least one pair).
  Adapter(Context& ctx, StFile model, const std::filesystem::path& model_path,
          std::shared_ptr<const data::Dataset> pairs, const AdaptConfig& cfg);
  AdaptResult run(const AdaptOptions& opt = {});

  const Graph& graph() const;
  const net::CheckpointInfo& model_info() const { return info_; }
  // Whether the adapted model runs its refinement block (the stage's refine switch).
  bool refine() const { return train_.stages[0].refine; }
  const AdaptCrop& crop() const { return crop_; }
  // The losses' weights it adapts with (AdaptConfig::lambdas, else the model's own).
  const Lambdas& lambdas() const { return train_.stages[0].lambdas; }
  // Writes the adapted weights as a model file (weights only, atomically), with the model's
  // metadata and the adaptation's: "adapted_from", "adapt_steps", "adapt_config", "lambdas".
  void save(const std::filesystem::path& path, int steps_run) const;

 private:
  Context& ctx_;
  StFile model_;
  std::filesystem::path model_path_;
  std::shared_ptr<const data::Dataset> pairs_;
  AdaptConfig cfg_;
  net::CheckpointInfo info_;
  AdaptCrop crop_;
  TrainConfig train_;
  std::unique_ptr<data::Loader> loader_;
  std::unique_ptr<StepGraph> step_;
};

}  // namespace occ::train
