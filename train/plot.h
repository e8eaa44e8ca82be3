#pragma once
// PNG plots of a training log (JSONL): the loss terms over steps (log scale), the
// validation EPE with the zero-flow EPE as a dashed level, and the fraction of warped pixels
// sampling outside the raw frame. Ticks at round values (train/plot_axis.h). Drawn with
// OpenCV, no other deps.
#include <filesystem>
#include <vector>

namespace occ::train {

// Writes <prefix>_loss.png, <prefix>_val.png (when the log has validations) and
// <prefix>_frame.png (when it has out-of-frame fractions: BDW on). Returns the files written.
// Throws std::runtime_error naming the log when it cannot be read or holds no training record.
std::vector<std::filesystem::path> plot_log(const std::filesystem::path& log,
                                            const std::filesystem::path& prefix);

}  // namespace occ::train
