#pragma once
// The benches' --conv-tuning flag: the context's conv2d tuning with "key=value,..."
// overrides (engine/ops/conv2d/tuning.h), for timing a variant against the default; and the
// tuning of the commands that only predict.
#include <string>

#include "engine/ops/conv2d/tuning.h"
#include "engine/runtime/context.h"

namespace occ::tools {

inline void apply_conv_tuning(Context& ctx, const std::string& overrides) {
  if (overrides.empty()) return;
  ops::Conv2dTuning t = ops::conv2d_tuning(ctx);
  t.apply(overrides);
  ctx.set_op_settings(t);
}

// A context that only predicts builds fewer conv pipelines (Conv2dTuning::for_inference):
// infer, eval and render without adaptation, and bench infer, which times them.
inline void use_inference_tuning(Context& ctx) {
  ctx.set_op_settings(ops::Conv2dTuning::for_inference(ctx));
}

// A context that predicts one pair and exits (`infer A B`, `render A B`) builds fewer
// still (Conv2dTuning::for_one_pair), at a slightly slower run it pays once.
inline void use_one_pair_tuning(Context& ctx) {
  ctx.set_op_settings(ops::Conv2dTuning::for_one_pair(ctx));
}

inline constexpr const char* kConvTuningHelp =
    "conv2d tuning overrides, key=value,... (engine/ops/conv2d/tuning.h; as "
    "$OCCFLOW_CONV_TUNING)";

}  // namespace occ::tools
