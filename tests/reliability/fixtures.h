#pragma once
// The fixture folder $F of docs/RELIABILITY.md's catalogues, built once per process: a tiny
// checkpoint and broken variants, a 6-pair synthetic set and broken copies, a trained 2-step
// run and copies with a broken last.safetensors, bad .flo files and images, config files.
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>

namespace occ::testing {

const std::filesystem::path& reliability_fixtures();
// Only the 6-pair synthetic set (what the fault catalogue needs), built once per process.
const std::filesystem::path& reliability_synth();
// The tiny training config of the fixtures (train.json): out_dir `out`, training set the
// synthetic set at `data`.
nlohmann::json tiny_train_config(const std::filesystem::path& out,
                                 const std::filesystem::path& data);

}  // namespace occ::testing
