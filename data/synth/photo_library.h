#pragma once
// The photographs a layered scene cuts its layers from: every image under a folder
// (scripts/fetch_photos.sh fills ~/.cache/occflow/photos), in path order, reduced so their
// longer side is at most max_side. Any file whose SHA-256 is on the exclusion list
// (photo_exclusions.h) is refused and reported, never loaded.
#include <filesystem>
#include <string>
#include <vector>

#include "data/synth/scene.h"

namespace occ::data::synth {

struct PhotoLibrary {
  std::vector<Photo> photos;
  std::vector<std::string> names;    // paths relative to the folder, in load order
  std::vector<std::string> sha256;   // of each loaded file
  std::vector<std::string> refused;  // "name: why" for each excluded file
  std::string digest;                // SHA-256 over the names and hashes: the set's identity
};

// Throws DataError naming the folder when it is missing or holds no usable photo, and
// naming the file when one cannot be decoded.
PhotoLibrary load_photo_library(const std::filesystem::path& dir, int max_side = 1024);

}  // namespace occ::data::synth
