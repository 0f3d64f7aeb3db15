// The mapping system: back-projects every active slot's depth image with its *estimated* pose
// into the slot's top-down grid (components/map.hpp): free / occupied / unknown cells, the
// largest saliency seen per cell, and the occupancy inflated by the agent radius for the planner.
#pragma once

#include <cmath>
#include <cstdint>
#include <span>

#include "components/camera.hpp"
#include "components/map.hpp"
#include "components/pose.hpp"
#include "engine/math.hpp"
#include "engine/table.hpp"

namespace cow {

// Heights are metres above the pose's floor point (pose.position.y is the floor).
struct MappingConfig {
  // |height| < floor_band: the floor, the cell is free. 0.10 m is the navmesh's max_climb: the
  // body climbs nothing taller, so anything higher is an obstacle to it.
  float floor_band = 0.10f;
  // Points from floor_band up to ceiling are obstacles; higher ones (the ceiling, lamps, wall
  // cabinets, the top of a door frame the body passes under) are ignored. Points below
  // -floor_band are ignored too: a house has one level, so they are depth noise rather than a
  // drop. Config::map_obstacle_top_m (1.3 m); at 1.9 m, wall cabinets hanging at 1.45 m over a
  // counter's edge closed kitchen passages the body drives through.
  float ceiling = 1.30f;
  float agent_radius = 0.18f;  // metres; kMapBlocked marks cells within it of an occupied cell
  float max_depth = 10.0f;     // metres along the optical axis; farther pixels are ignored
  MapGrid grid;                // the cell size and the cells a side of every slot's map
  // Every pixel_stride-th row and column is back-projected (1: all of them).
  int32_t pixel_stride = 1;
  // A free-space ray is walked for every ray_stride-th image column (see mappingSystem). Rays
  // of columns ray_stride apart are ray_stride * 2 tan(hfov / 2) / width radians apart at most,
  // so at 2 (224 pixels, HFOV 90) they leave no cell between them out to 7 m; farther out the
  // floor points themselves fill in. 2 halves the walks' cost (a third of the system's at 1).
  int32_t ray_stride = 2;
};

// Throws cow::Error("mapping", ...) unless 0 < floor_band < ceiling (finite), 0 <= agent_radius
// <= 2, 0 < max_depth <= 100, both strides are 1..64, and the grid has 0.02..1 m cells and
// 8..4096 cells a side.
void checkMappingConfig(const MappingConfig& config);

// A cell of the grid: row = +Z, column = +X. May lie outside the grid.
struct MapIndex {
  int32_t row = 0, col = 0;
};
inline bool inMap(const MapGrid& grid, MapIndex c) { return grid.contains(c.col, c.row); }
// Element of a [size, size] layer holding an in-grid cell.
inline int32_t cellOffset(const MapGrid& grid, MapIndex c) { return grid.index(c.col, c.row); }

// A row or column coordinate in cells, rounded down; NaN and anything beyond 1e8 cells is
// clamped to +-1e8 (still off the grid) so that the conversion is always defined.
inline int32_t mapCoordinate(float cells) {
  const float f = std::floor(cells);
  return f > -1e8f ? (f < 1e8f ? static_cast<int32_t>(f) : 100000000) : -100000000;
}
// The cell holding world point (x, z), for a grid whose cell (0, 0) has its low corner at
// `origin` (kMapOrigin). Rounds down, so a point on a cell boundary belongs to the higher cell.
// The same cell as systems/policy's flat-index worldToCell, as a (row, column) pair that may
// lie off the grid.
inline MapIndex worldToMapIndex(const MapGrid& grid, Vec2f origin, float x, float z) {
  return {mapCoordinate((z - origin.y) / grid.cell_m), mapCoordinate((x - origin.x) / grid.cell_m)};
}
// World (x, z) of a cell's centre, returned as Vec2f{x, z}.
inline Vec2f cellCentre(const MapGrid& grid, Vec2f origin, int32_t row, int32_t col) {
  return {origin.x + (static_cast<float>(col) + 0.5f) * grid.cell_m,
          origin.y + (static_cast<float>(row) + 0.5f) * grid.cell_m};
}

// Adds kMapOccupancy, kMapSaliency ([grid.size, grid.size] each), kMapBlocked (a bit a cell),
// kMapOrigin and kMapResetRequest, zero-initialised: every cell unknown, nothing blocked, saliency
// 0.
void addMapColumns(Table& table, const MapGrid& grid);

// Starts a slot's map afresh for an episode starting at `start` (or a map reset): every cell
// unknown and unblocked, saliency 0, and the origin placed so that the start is the grid's
// centre: the centre of cell (size / 2, size / 2) (128, 128 by default), half a cell from the
// grid's exact middle (a corner), so that rounding can never put the start in a neighbouring
// cell. The yaw is not used: the grid is axis-aligned.
void resetMap(Table& table, int32_t slot, const Pose& start, const MapGrid& grid);

// Forgets the slot's map: occupancy unknown, nothing blocked, and saliency 0 too, because a map
// that leaves no frontier reachable no longer matches the world (drift, a phantom obstacle), and
// saliency placed in it is as stale as its occupancy. kMapOrigin is kept.
void resetSlotMap(Table& table, int32_t slot);

// For every active slot (kActive; absent: all), first performs a pending kMapResetRequest
// (resetSlotMap, and the request is cleared), then folds the current kDepth image, seen from the
// slot's kEstimatedPose (the agent never sees its true pose), into its map; reads kSaliency
// too when the table has it. Per pixel with 0 < depth <= max_depth, at height h above the floor:
//  - |h| < floor_band: its cell is free; floor_band <= h <= ceiling: occupied; else ignored;
//  - kMapSaliency = max(cell, the pixel's saliency) for every point not ignored.
// Free space: the pixels of one image column lie in one vertical plane through the eye, so
// their floor points lie on one top-down ray from the agent; walking that ray (every cell it
// crosses, 2D DDA) out to the column's farthest floor point frees every cell between the agent
// and each of the column's floor points, one walk a column (every ray_stride-th) rather than
// one a pixel. This also frees the floor too close to the camera to be in view (0.88 m ahead at
// HFOV 90). A walk can cross the hidden floor behind a low obstacle when the floor beyond it is
// seen over it. The agent's own cell is always freed.
// Occupied wins: a cell once occupied stays occupied until resetMap, whatever a later frame
// says (as CoW does); with dead reckoning a drifting pose would otherwise erase real walls, and
// the explorer resets the map when stale obstacles leave it no frontier. So the result of a
// frame does not depend on the order its pixels are visited in, and kMapBlocked is kept up to
// date incrementally: each newly occupied cell blocks the cells whose centres lie within
// agent_radius of its centre (a disc; at 0.18 m the 3x3 block). Cells off the grid are ignored.
// No heap allocation; each slot's map depends only on its own images and pose, so the result
// is the same for any thread count or batch. The config is expected to pass checkMappingConfig.
void mappingSystem(const Camera& camera, const MappingConfig& config, Table& table);

// A frame reduced to one record per free-space ray column (every ray_stride-th image column),
// what drift-corrected mapping keeps of a keyframe to fuse it again at a corrected pose and
// what scan matching aligns. Depths are z-depths in millimetres (0: none), saliency in 1/65535.
struct ScanColumn {
  uint16_t obstacle_mm = 0;  // the column's nearest obstacle point (floor band .. ceiling)
  uint16_t floor_mm = 0;     // its farthest floor point: the free-space ray's end
  uint16_t saliency_mm = 0;  // its most salient point not ignored
  uint16_t saliency = 0;
};
static_assert(sizeof(ScanColumn) == 8);

// Columns in a frame's scan: ceil(width / ray_stride).
int32_t scanColumnCount(const Camera& camera, const MappingConfig& config);
// Column k's ray: a point at z-depth d lies at (d, d * slope) in the agent's frame (forward,
// right).
float scanColumnSlope(const Camera& camera, const MappingConfig& config, int32_t column);
// The scan of one frame (depth and optional saliency, [height, width] each) into `out`
// (scanColumnCount records), with mappingSystem's rules for which points count.
void scanFrame(const Camera& camera, const MappingConfig& config, const float* depth,
               const float* saliency, std::span<ScanColumn> out);
// Folds a scan seen from `pose` into the slot's map as mappingSystem folds a frame: the agent's
// cell and every column's ray out to its floor point free, its obstacle occupied (and blocked
// around), its salient point's saliency kept if larger.
void fuseScan(const Camera& camera, const MappingConfig& config, std::span<const ScanColumn> scan,
              const Pose& pose, Table& table, int32_t slot);

// Recomputes a whole blocked layer (kMapBlocked's bits) from an occupancy layer ([size, size])
// with the same disc as mappingSystem, for callers that edit occupancy or want another radius.
void inflateOccupancy(const MapGrid& grid, std::span<const uint8_t> occupancy, float agent_radius,
                      std::span<uint64_t> blocked);

}  // namespace cow
