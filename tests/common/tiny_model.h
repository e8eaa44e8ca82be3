#pragma once
// The tiny model of the end-to-end training tests (a config's "model" value): every layer
// 4 channels wide, so a 64 x 64 step takes a fraction of a second on lavapipe.
namespace occ::testing {

inline constexpr const char* kTinyModelJson =
    R"({"preset": "custom", "pyramid_channels": [4, 4, 4, 4, 4, 4], "nc": 4,
        "estimator_widths": [4, 4, 4, 4, 4], "context_widths": [4, 4, 4, 4, 4, 4],
        "appflow_encoder": [4, 4], "appflow_estimator": [4, 4, 4, 4, 4],
        "appflow_context": [4, 4, 4, 4, 4, 4], "final_refine": false})";

}  // namespace occ::testing
