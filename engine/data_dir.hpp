// Where cow's data files live (category table, CLIP vocabulary and prompt templates).
#pragma once

#include <filesystem>

namespace cow {

// $COW_DATA_DIR when set, else the source tree's data/ (COW_SOURCE_DATA_DIR).
std::filesystem::path dataDir();

}  // namespace cow
