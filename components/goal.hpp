// What each slot is looking for: an index into the run's list of goal texts (a benchmark
// category like "plant", or any free text for the CLIP localizers).
#pragma once

#include <cstdint>

#include "engine/table.hpp"

namespace cow {

inline constexpr ColumnKey<int32_t> kGoalIndex{"goal_index"};

}  // namespace cow
