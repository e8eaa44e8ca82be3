#pragma once
// PNG plots of a training log (JSONL): the loss terms over steps (log scale) and the
// validation EPE with the zero-flow EPE beside it. Drawn with OpenCV, no other deps.
#include <filesystem>
#include <vector>

namespace occ::train {

// Writes <prefix>_loss.png and <prefix>_val.png (the latter only when the log has
// validations). Returns the files written. Throws std::runtime_error naming the log when
// it cannot be read or holds no training record.
std::vector<std::filesystem::path> plot_log(const std::filesystem::path& log,
                                            const std::filesystem::path& prefix);

}  // namespace occ::train
