#pragma once
// Inference with a trained OccInpFlow checkpoint (docs/INFERENCE.md): the configuration
// comes from the checkpoint's metadata; one forward-only graph (no backward, no optimizer)
// is built and compiled per input size and batch, and rebuilt only when they change.
//
// The graph: images (2N x 3 x h x w, [I1; I2], RGB in [0, 1]) -> replicate-pad right and
// bottom to multiples of 64 (SPEC §1) -> the network -> crop the flows back to h x w ->
// the occlusion mask of SPEC §3 on those cropped output flows (M_f = the first N samples,
// M_b the last N). Where only V_f is asked for and the refinement is off, the network
// decodes the forward direction alone and there is no mask. Images and results are plain planar
// floats, so this layer needs nothing from data/ (tools/ converts).
#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "engine/io/safetensors.h"
#include "engine/runtime/context.h"
#include "net/config.h"
#include "net/model_checkpoint.h"
#include "net/tiles.h"

namespace occ {
class Graph;
}

namespace occ::net {

// A planar RGB image, 3 x h x w floats in [0, 1] (R, G, B), borrowed.
struct ImageView {
  int w = 0, h = 0;
  const float* data = nullptr;
};

// What predict() returns beside V_f. M_f needs V_b, so kFlowAndMask and kBothDirections
// decode both directions; kFlow decodes the forward one alone where the refinement is off
// (half the decoder's work; the same V_f, bit for bit).
enum class Outputs { kFlow, kFlowAndMask, kBothDirections };

struct FlowPrediction {
  int w = 0, h = 0;
  std::vector<float> flow;     // forward V_f, 2 x h x w (u then v, pixels)
  std::vector<float> flow_b;   // backward V_b, 2 x h x w; kBothDirections only
  std::vector<uint8_t> occ;    // M_f, h x w, 1 = occluded; empty for kFlow
  std::vector<uint8_t> occ_b;  // M_b; kBothDirections only
};

struct PredictorOptions {
  ContextOptions context;       // device choice (--device) when the predictor owns its context
  std::optional<bool> refine;   // default: metadata "refine" when stored, else on
  std::optional<float> alpha1;  // occlusion check; default: metadata "alpha1", else 0.05
  std::optional<float> alpha2;  // default: metadata "alpha2", else 0.5
  TileOptions tiles;            // frames past tiles.max_pixels are predicted in tiles (tiles.h)
};

class FlowPredictor {
 public:
  // Reads the checkpoint (weights kept on the host for rebuilds) and makes a context from
  // opts.context. Throws FileError naming the file when it is missing or not a checkpoint.
  explicit FlowPredictor(const std::filesystem::path& checkpoint,
                         const PredictorOptions& opts = {});
  // The same on a caller's context (which must outlive the predictor).
  FlowPredictor(Context& ctx, const std::filesystem::path& checkpoint,
                const PredictorOptions& opts = {});
  // No checkpoint: the model `cfg`, weights copied from a live graph that declares the same
  // parameters (a training graph) by use_weights_of(), before the first predict(). refine
  // and the alphas default to on / 0.05 / 0.5.
  FlowPredictor(Context& ctx, const ModelConfig& cfg, const PredictorOptions& opts = {});
  ~FlowPredictor();
  FlowPredictor(const FlowPredictor&) = delete;
  FlowPredictor& operator=(const FlowPredictor&) = delete;

  // One pair (both h x w); `outputs` says what besides V_f.
  // A frame past the tile budget (PredictorOptions::tiles) is predicted tile by tile.
  FlowPrediction predict(const ImageView& img1, const ImageView& img2,
                         Outputs outputs = Outputs::kFlow);
  // A batch of pairs of one size, run as one 2N batch (pairs past the tile budget one by one).
  std::vector<FlowPrediction> predict_batch(const std::vector<ImageView>& img1,
                                            const std::vector<ImageView>& img2,
                                            Outputs outputs = Outputs::kFlow);

  // Takes the weights from `source` now and at every graph rebuild (source must outlive the
  // predictor or the next call). Call again after the source's weights change.
  void use_weights_of(const Graph& source);
  // Whether the refinement block runs; a change rebuilds the graph at the next predict().
  void set_refine(bool refine);

  const ModelConfig& config() const { return info_.config; }
  const CheckpointInfo& info() const { return info_; }
  bool refine() const { return refine_; }
  float alpha1() const { return alpha1_; }
  float alpha2() const { return alpha2_; }
  Context& context() { return *ctx_; }
  // Graph builds so far (a new size or batch rebuilds; the same one reuses).
  int builds() const { return builds_; }
  // Wall time of the last graph build (compile + weight upload) and of the last run.
  double build_seconds() const { return build_s_; }
  double run_seconds() const { return run_s_; }
  // The padded network input size of the current graph (multiples of 64); 0 before any run.
  int padded_w() const { return pad_w_; }
  int padded_h() const { return pad_h_; }
  // Tiles the last predict() used (1: the whole frame in one graph).
  int last_tiles() const { return last_tiles_; }

  // The smallest multiple of 64 >= n (n >= 1).
  static int padded_size(int n) { return (n + 63) / 64 * 64; }

 private:
  void init(const std::filesystem::path& checkpoint, const PredictorOptions& opts);
  // both: decode both directions and compute the masks (else V_f alone, refine off).
  void build(int w, int h, int n, bool both);
  void copy_weights_from_source();
  FlowPrediction predict_tiled(const ImageView& img1, const ImageView& img2, Outputs outputs,
                               const TilePlan& plan);
  std::vector<FlowPrediction> run_batch(const std::vector<ImageView>& img1,
                                        const std::vector<ImageView>& img2, Outputs outputs);

  std::unique_ptr<Context> owned_ctx_;
  Context* ctx_ = nullptr;
  std::filesystem::path path_;
  StFile weights_;
  const Graph* source_ = nullptr;  // weights from a live graph instead of weights_
  CheckpointInfo info_;
  bool refine_ = true;
  float alpha1_ = 0.05f, alpha2_ = 0.5f;
  TileOptions tiles_;
  int last_tiles_ = 1;
  std::unique_ptr<Graph> graph_;
  int w_ = 0, h_ = 0, n_ = 0, pad_w_ = 0, pad_h_ = 0;
  bool both_ = false;  // the graph decodes both directions and has the masks
  int builds_ = 0;
  double build_s_ = 0, run_s_ = 0;
};

}  // namespace occ::net
