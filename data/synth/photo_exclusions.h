#pragma once
// Images that are evaluation material and must never become training photos: every image
// of ../shared/data and the copies of benchmark frames that Debian's packages ship
// (opencv-doc's RubberWhale, aloe and basketball files, scikit-image's motorcycle pair).
// Matched by the SHA-256 of the file's bytes, so a renamed copy is caught too.
#include <span>
#include <string>

namespace occ::data::synth {

struct ExcludedImage {
  const char* sha256;  // 64 lower-case hex digits
  const char* what;    // where it comes from
};

std::span<const ExcludedImage> excluded_images();
// The entry whose hash is sha256, or nullptr.
const ExcludedImage* find_excluded(const std::string& sha256);

}  // namespace occ::data::synth
