#pragma once
// The benches' --conv-tuning flag: the context's conv2d tuning with "key=value,..."
// overrides (engine/ops/conv2d/tuning.h), for timing a variant against the default.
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

inline constexpr const char* kConvTuningHelp =
    "conv2d tuning overrides, key=value,... (engine/ops/conv2d/tuning.h; as "
    "$OCCFLOW_CONV_TUNING)";

}  // namespace occ::tools
