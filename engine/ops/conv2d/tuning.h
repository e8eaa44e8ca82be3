#pragma once
// How conv2d runs on a device: the kernel family and the knobs of the packed kernels, in
// one value chosen once per context (conv2d_tuning(ctx): Conv2dTuning::for_device, then
// the overrides of $OCCFLOW_CONV_TUNING) and passed to every conv2d function. Tests pass
// their own (to force a slicing, a grid, a variant); `occflow bench ops --conv-tuning`
// times a variant against the default. docs/BENCH.md has the measurements behind the
// defaults.
#include <cstdint>
#include <string>
#include <string_view>

namespace occ {
class Context;
}

namespace occ::ops {

struct Conv2dTuning {
  // The packed kernels (conv2d_conv.comp and friends: a subgroup of 8 with shuffles and
  // 64-bit integers), else the plain ones (conv2d_naive_*.comp). `naive=1` forces plain.
  bool packed = true;
  // A dense block's convs read one packed mirror of their input (nn::DenseInput).
  bool mirrors = true;
  // One packing of a weight serves every conv of a recording until it is written.
  bool share_packed_weights = true;
  // Input packing: 4 pixels a texel fetch where aligned; small planes in one flat range.
  bool pack_vec4 = true, pack_flat = true;
  // The conv kernel stores a lane's 4 consecutive outputs as one vec4 where aligned.
  bool conv_vec4_store = true;
  // Dilated convs (dilation > 1) of every rate share one pipeline a tile, the dilation a
  // push constant; off, each rate is its own specialisation (more pipelines to build).
  bool dil_shared = true;
  // With dil_shared: the 3x3 stride-1 convs of rate 1 take the dilated convs' pipeline too
  // (the rate 1 a push constant, and no vec4 stores), one pipeline fewer a tile to build and
  // a slightly slower run: a one-pair job's choice (for_one_pair), not a video's.
  bool dil_shared_rate1 = false;
  // Grad-weight: a 3x3 stride-1 conv's workgroups take all 3 kernel rows; lanes take
  // stacks of rows; slots a lane an iteration (1-4; 1 keeps the row-by-row loop where rows
  // fill the lanes); pixels a lane (P).
  bool gw_all_rows = true, gw_stacked = true;
  int gw_pieces = 2, gw_p = 2;
  // Grad-weight: output blocks of 8 channels a workgroup (1 or 2, where a conv has two or
  // more): 2 reads each x pixel once for both, 5-10 % faster at 16 lanes and one more
  // pipeline or so a graph to build; the sums are the same either way. 0 = by the lanes
  // (grad_weight_blocks(): 2 at 16 lanes, where it was measured; 1 at 8).
  int gw_blocks = 0;
  // Rows of 4 pixels a lane (R = 2, P = 4) where a row's pixels are adjacent and aligned,
  // else R = 4, P = 2 everywhere: 3-8 % faster in a training step's narrow grad-inputs, but
  // off, a graph needs fewer conv pipelines (lite inference 8 instead of 13, as fast).
  bool rows4 = true;
  // A lone output block narrower than 8 M channels computes only its channels, a lone input
  // block under 8 channels multiplies only its channels (the conv kernel's NCH and CU); off,
  // both take the whole block (the padding's products are not stored, or are zero), so
  // those convs share the full blocks' pipeline (inference: fewer pipelines to build).
  bool partial_blocks = true;
  // The conv kernel's rows an invocation are cut to the rows a column of outputs has (a
  // small map, or a dilation near its height); off, the tile keeps its rows there (those
  // past the end are computed and not stored), so those convs share the tile's pipeline.
  bool fit_rows = true;
  // Lanes a workgroup of the conv and grad-weight kernels (one subgroup): 8, or 16 where
  // the device's subgroups are 16 wide (lavapipe at 512 bits: twice the work an instruction).
  int lanes = 8;
  // The conv kernel's tile: P pixels x R rows x 8 M channels a lane; 0 = by shape.
  int tile_p = 0, tile_r = 0, tile_m = 0;
  // The packed operands of one dispatch stay under this many bytes (bigger batches run
  // in slices of samples, a big sample in chunks of channel blocks).
  uint64_t max_packed_bytes = 64ull << 20;
  // Workgroups a grid row holds before the grid adds rows (maxComputeWorkGroupCount[0]).
  uint32_t max_grid_x = 65535;

  // The device's choice (packed where it supports the kernels), then $OCCFLOW_CONV_TUNING.
  static Conv2dTuning for_device(Context& ctx);
  // The same for a context that only predicts (infer, eval and render without adaptation,
  // bench infer): rows4, partial_blocks and fit_rows off, since there the pipelines' build
  // is most of a user's wait.
  static Conv2dTuning for_inference(Context& ctx);
  // for_inference with dil_shared_rate1 on, for a context that predicts one pair (`occflow
  // infer A B`, `render A B`): there the build is most of the wait, and the run is paid once.
  static Conv2dTuning for_one_pair(Context& ctx);
  // gw_blocks, or its default for these lanes.
  int grad_weight_blocks() const { return gw_blocks ? gw_blocks : lanes == 16 ? 2 : 1; }
  // Applies "key=value,key=value" (the field names above, naive=1 for packed=0); throws
  // std::invalid_argument naming an unknown key or a bad value.
  void apply(std::string_view overrides);
  // The fields as "key=value,..." (bench output).
  std::string str() const;
};

// The context's tuning (made once, on first use).
const Conv2dTuning& conv2d_tuning(Context& ctx);

}  // namespace occ::ops
