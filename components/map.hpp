// The agent's own top-down map, one per slot, built from depth at the *estimated* pose. A grid
// of MapGrid::size x size cells of MapGrid::cell_m metres: column = +X, row = +Z, cell (0, 0) at
// the slot's kMapOrigin (world x, z of the cell's low corner). The origin is set when the
// episode starts so that the start pose is the grid's centre.
#pragma once

#include <bit>
#include <cmath>
#include <cstdint>

#include "engine/math.hpp"
#include "engine/table.hpp"

namespace cow {

// The side of the square every map covers, whatever its cell size: a house fits with the
// start anywhere in it.
inline constexpr float kMapExtentM = 32.0f;

// The map's geometry. A cell's flat index is row * size + column.
struct MapGrid {
  float cell_m = 0.125f;  // metres
  int32_t size = 256;     // cells a side: kMapExtentM / cell_m

  int32_t cells() const { return size * size; }
  int32_t index(int32_t col, int32_t row) const { return row * size + col; }
  // A power-of-two side (the default 256) divides by masking and shifting: the planner's inner
  // loops turn cells into coordinates millions of times a tick.
  int32_t col(int32_t cell) const { return pow2() ? cell & (size - 1) : cell % size; }
  int32_t row(int32_t cell) const {
    return pow2() ? cell >> std::countr_zero(static_cast<uint32_t>(size)) : cell / size;
  }
  bool pow2() const { return (size & (size - 1)) == 0; }
  bool contains(int32_t col, int32_t row) const {
    return col >= 0 && col < size && row >= 0 && row < size;
  }
};

// The grid of `cell_m` cells covering kMapExtentM: the even cell count nearest 32 m / cell_m
// (even, so that the start sits in the cell just past the middle). 0.125 m gives 256 cells.
inline MapGrid mapGridFor(float cell_m) {
  const auto half = static_cast<int32_t>(std::lround(kMapExtentM / cell_m / 2.0f));
  return MapGrid{cell_m, 2 * (half > 1 ? half : 1)};
}

enum class MapCell : uint8_t { kUnknown = 0, kFree = 1, kOccupied = 2 };

// [size, size] uint8 MapCell, row-major (row = z, column = x).
inline constexpr ColumnKey<uint8_t> kMapOccupancy{"map_occupancy"};
// [blockedWords(grid)] uint64: occupancy inflated by the agent radius (c-space), a bit a cell
// (cell i is bit i % 64 of word i / 64), set = blocked. Bits, not bytes: 8 kB a slot at 256 x 256.
inline constexpr ColumnKey<uint64_t> kMapBlocked{"map_blocked"};
inline int64_t blockedWords(const MapGrid& grid) { return (int64_t{grid.cells()} + 63) / 64; }
inline bool isBlocked(const uint64_t* blocked, int32_t cell) {
  return ((blocked[cell >> 6] >> (cell & 63)) & 1u) != 0;
}
inline void setBlocked(uint64_t* blocked, int32_t cell) {
  blocked[cell >> 6] |= uint64_t{1} << (cell & 63);
}
// [size, size] float32: the largest localizer saliency seen in the cell, 0..1.
inline constexpr ColumnKey<float> kMapSaliency{"map_saliency"};
// World (x, z) of cell (0, 0)'s low corner.
inline constexpr ColumnKey<Vec2f> kMapOrigin{"map_origin"};
// 1: the policy asks for the slot's map to be forgotten; mapping clears the map (and this)
// before it folds in the next frame.
inline constexpr ColumnKey<int32_t> kMapResetRequest{"map_reset_request"};

}  // namespace cow
