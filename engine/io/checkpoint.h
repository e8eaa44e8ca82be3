#pragma once
// Graph parameters (and Adam moments) to and from safetensors: parameters under their
// names, moments under "adam.m." / "adam.v." + name, the optimizer step and any caller
// metadata (model config, preset, stage, rng state...) as strings in __metadata__.
#include <filesystem>
#include <map>
#include <string>

#include "engine/graph/graph.h"
#include "engine/io/safetensors.h"

namespace occ {

void save_checkpoint(const std::filesystem::path& path, Graph& g,
                     const std::map<std::string, std::string>& metadata,
                     bool with_optimizer = true);

// Loads parameters by name, checking that every graph parameter is present with the same
// shape, that the file holds no unknown parameter and no NaN or Inf. Adam moments (when
// with_optimizer: all of them, or none and Adam starts afresh with a note; some missing is
// an error) and the step are restored too. Returns the metadata.
std::map<std::string, std::string> load_checkpoint(const std::filesystem::path& path, Graph& g,
                                                   bool with_optimizer = true);
// The same checks against an already read file.
void load_into(const StFile& file, const std::filesystem::path& path, Graph& g,
               bool with_optimizer);
// Throws FileError naming the file and the tensor when any value is NaN or Inf.
void require_finite(const StFile& file, const std::filesystem::path& path);
// The checks of a resume that need no graph: require_finite, and Adam moments for every
// parameter or for none.
void require_training_state(const StFile& file, const std::filesystem::path& path);

}  // namespace occ
