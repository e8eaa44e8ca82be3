#pragma once
// One opener per benchmark layout; open_dataset() dispatches to these.
#include <filesystem>
#include <memory>
#include <string>

#include "data/dataset.h"

namespace occ::data {

std::unique_ptr<Dataset> open_chairs(const std::filesystem::path& root, const std::string& split,
                                     const std::string& name);
std::unique_ptr<Dataset> open_sintel(const std::filesystem::path& root, const std::string& pass,
                                     const std::string& split);
std::unique_ptr<Dataset> open_kitti(const std::filesystem::path& root, int year,
                                    const std::string& split);
std::unique_ptr<Dataset> open_middlebury(const std::filesystem::path& root);
std::unique_ptr<Dataset> open_frames(const std::filesystem::path& root, int stride);
std::unique_ptr<Dataset> open_video(const std::filesystem::path& file, int stride);

}  // namespace occ::data
