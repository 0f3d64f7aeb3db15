// Which episode a slot is running: whether it runs one at all and in which loaded scene.
// int32_t rather than bool so the columns export as plain tensors.
#pragma once

#include <cstdint>

#include "engine/table.hpp"

namespace cow {

// 1 while the slot runs an episode, 0 when it is free (its images are left untouched).
inline constexpr ColumnKey<int32_t> kActive{"active"};
// Index of the slot's scene in the world's list of loaded scenes (the order they were loaded in).
inline constexpr ColumnKey<int32_t> kSceneIndex{"scene_index"};

}  // namespace cow
