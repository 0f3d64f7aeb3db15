// The agent's own top-down map, one per slot, built from depth at the *estimated* pose. A grid
// of kMapSize x kMapSize cells of kMapCell metres: column = +X, row = +Z, cell (0, 0) at the
// slot's kMapOrigin (world x, z of the cell's low corner). The origin is set when the episode
// starts so that the start pose is the grid's centre.
#pragma once

#include <cstdint>

#include "engine/math.hpp"
#include "engine/table.hpp"

namespace cow {

inline constexpr int32_t kMapSize = 256;   // cells a side: 32 m at 0.125 m
inline constexpr float kMapCell = 0.125f;  // metres

enum class MapCell : uint8_t { kUnknown = 0, kFree = 1, kOccupied = 2 };

// [kMapSize, kMapSize] uint8 MapCell, row-major (row = z, column = x).
inline constexpr ColumnKey<uint8_t> kMapOccupancy{"map_occupancy"};
// [kMapSize, kMapSize] uint8: occupancy inflated by the agent radius (c-space), 1 = blocked.
inline constexpr ColumnKey<uint8_t> kMapBlocked{"map_blocked"};
// [kMapSize, kMapSize] float32: the largest localizer saliency seen in the cell, 0..1.
inline constexpr ColumnKey<float> kMapSaliency{"map_saliency"};
// World (x, z) of cell (0, 0)'s low corner.
inline constexpr ColumnKey<Vec2f> kMapOrigin{"map_origin"};
// 1: the policy asks for the slot's map to be forgotten; mapping clears the map (and this)
// before it folds in the next frame.
inline constexpr ColumnKey<int32_t> kMapResetRequest{"map_reset_request"};

}  // namespace cow
