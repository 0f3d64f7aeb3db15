#include "systems/mapping.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <string>

#include "components/episode.hpp"
#include "components/observation.hpp"
#include "components/odometry.hpp"
#include "components/saliency.hpp"
#include "engine/error.hpp"
#include "engine/trace.hpp"
#include "systems/grid_walk.hpp"

namespace cow {
namespace {

inline MapIndex cellAt(float u, float v) { return {floorToInt(v), floorToInt(u)}; }

// The disc kMapBlocked stamps around an occupied cell: offsets with dr^2 + dc^2 <= r2 (cells).
struct Disc {
  int32_t reach = 0;  // largest |dr| or |dc|
  float r2 = 0;       // radius squared, in cells^2
};

Disc discOf(float agent_radius, const MapGrid& grid) {
  const float r = std::max(agent_radius, 0.0f) * (1.0f / grid.cell_m);
  return Disc{static_cast<int32_t>(std::floor(r)), r * r};
}

void stampDisc(const MapGrid& grid, const Disc& disc, MapIndex centre, uint64_t* blocked) {
  for (int32_t dr = -disc.reach; dr <= disc.reach; ++dr) {
    const int32_t row = centre.row + dr;
    if (row < 0 || row >= grid.size) continue;
    for (int32_t dc = -disc.reach; dc <= disc.reach; ++dc) {
      const int32_t col = centre.col + dc;
      if (col < 0 || col >= grid.size) continue;
      if (static_cast<float>(dr * dr + dc * dc) > disc.r2) continue;
      setBlocked(blocked, grid.index(col, row));
    }
  }
}

// Per-call camera constants, the same ray grid as systems/render: the ray through pixel
// (px, py) is forward + right * cx(px) + up * cy(py), its component along forward 1, so a point
// at z-depth d is eye + ray * d.
struct Lens : ImagePlane {
  int32_t width, height;
  float camera_height;
  float cx(int32_t px) const { return (static_cast<float>(px) + 0.5f) * step_x - half_x; }
  float cy(int32_t py) const { return half_y - (static_cast<float>(py) + 0.5f) * step_y; }
};

Lens lensOf(const Camera& camera) {
  Lens l{};
  l.width = camera.width;
  l.height = camera.height;
  static_cast<ImagePlane&>(l) = imagePlaneOf(camera);
  l.camera_height = camera.camera_height;
  return l;
}

// One slot's map layers, [grid.cells()] each (blocked in bits).
struct SlotMap {
  MapGrid grid;
  uint8_t* occupancy;
  uint64_t* blocked;
  float* saliency;
};

inline void markFree(const SlotMap& m, int32_t i) {
  if (m.occupancy[i] == static_cast<uint8_t>(MapCell::kUnknown))
    m.occupancy[i] = static_cast<uint8_t>(MapCell::kFree);
}

inline void markOccupied(const SlotMap& m, const Disc& disc, MapIndex c) {
  uint8_t& cell = m.occupancy[cellOffset(m.grid, c)];
  if (cell == static_cast<uint8_t>(MapCell::kOccupied)) return;
  cell = static_cast<uint8_t>(MapCell::kOccupied);
  stampDisc(m.grid, disc, c, m.blocked);
}

// Frees every cell the segment (u0, v0) -> (u1, v1) crosses, both ends included; coordinates in
// cells (u = column, v = row).
void walkFree(const SlotMap& m, float u0, float v0, float u1, float v1) {
  walkSegmentCells(u0, v0, u1, v1, [&m](int32_t col, int32_t row) {
    if (m.grid.contains(col, row)) markFree(m, m.grid.index(col, row));
  });
}

// A pose seen on the map: the agent in cell units (u = column, v = row; the camera is straight
// above it) and the top-down direction of an image column's rays.
struct MapView {
  float au, av;
  float fx, fz, rx, rz;  // forward and right, per metre
  float cells_per_metre;
  // Cells per metre of z-depth along the column whose rays have lateral slope cx.
  float du(float cx) const { return (fx + rx * cx) * cells_per_metre; }
  float dv(float cx) const { return (fz + rz * cx) * cells_per_metre; }
};

// The view from `pose`; frees the agent's own cell, as every frame does.
MapView viewFrom(const Pose& pose, Vec2f origin, const SlotMap& m) {
  const float s = std::sin(pose.yaw), c = std::cos(pose.yaw);
  MapView v{};
  // forwardOf(yaw) = (-sin, 0, -cos); right = forward x up = (cos, 0, -sin).
  v.fx = -s;
  v.fz = -c;
  v.rx = c;
  v.rz = -s;
  v.cells_per_metre = 1.0f / m.grid.cell_m;
  v.au = (pose.position.x - origin.x) * v.cells_per_metre;
  v.av = (pose.position.z - origin.y) * v.cells_per_metre;
  const MapIndex agent = cellAt(v.au, v.av);
  if (inMap(m.grid, agent)) markFree(m, cellOffset(m.grid, agent));
  return v;
}

void mapSlot(const Lens& lens, const MappingConfig& config, const Disc& disc, const Pose& pose,
             Vec2f origin, const float* depth, const float* saliency, const SlotMap& m) {
  const MapView view = viewFrom(pose, origin, m);
  const float au = view.au, av = view.av;

  const int32_t ps = config.pixel_stride, rs = config.ray_stride;
  for (int32_t px = 0; px < lens.width; ++px) {
    const bool points = px % ps == 0, walk = px % rs == 0;
    if (!points && !walk) continue;
    const float cx = lens.cx(px);
    // Top-down direction of the column's plane, per metre of z-depth, in cells.
    const float du = view.du(cx), dv = view.dv(cx);
    float farthest_floor = 0;
    // Consecutive pixels of a column mostly land in one cell (a wall's pixels all do), so the
    // map is written once per run of them: occupied if any was, the run's largest saliency.
    MapIndex run{-1, -1};
    bool run_occupied = false;
    float run_saliency = 0;
    const auto flush = [&] {
      if (!inMap(m.grid, run)) return;
      const int32_t i = cellOffset(m.grid, run);
      if (run_occupied)
        markOccupied(m, disc, run);
      else
        markFree(m, i);
      if (saliency != nullptr) m.saliency[i] = std::max(m.saliency[i], run_saliency);
    };
    for (int32_t py = 0; py < lens.height; py += ps) {
      const int32_t pixel = py * lens.width + px;
      const float d = depth[pixel];
      if (!(d > 0.0f && d <= config.max_depth)) continue;  // no hit (0), too far, or NaN
      const float h = lens.camera_height + lens.cy(py) * d;
      const bool floor = std::abs(h) < config.floor_band;
      if (!floor && !(h >= config.floor_band && h <= config.ceiling)) continue;
      if (floor) farthest_floor = std::max(farthest_floor, d);
      if (!points) continue;
      const MapIndex cell = cellAt(au + du * d, av + dv * d);
      const float sal = saliency != nullptr ? saliency[pixel] : 0.0f;
      if (cell.row != run.row || cell.col != run.col) {
        flush();
        run = cell;
        run_occupied = !floor;
        run_saliency = sal;
      } else {
        run_occupied = run_occupied || !floor;
        run_saliency = std::max(run_saliency, sal);
      }
    }
    if (points) flush();
    if (walk && farthest_floor > 0.0f)
      walkFree(m, au, av, au + du * farthest_floor, av + dv * farthest_floor);
  }
}

}  // namespace

void checkMappingConfig(const MappingConfig& config) {
  const auto fail = [](const std::string& what) { throw Error("mapping", what); };
  if (!(config.floor_band > 0.0f && std::isfinite(config.floor_band)))
    fail("floor band " + std::to_string(config.floor_band) + " m is not a positive number");
  if (!(config.ceiling > config.floor_band && std::isfinite(config.ceiling)))
    fail("ceiling " + std::to_string(config.ceiling) + " m is not above the floor band");
  if (!(config.agent_radius >= 0.0f && config.agent_radius <= 2.0f))
    fail("agent radius " + std::to_string(config.agent_radius) + " m is not in 0..2");
  if (!(config.max_depth > 0.0f && config.max_depth <= 100.0f))
    fail("maximum depth " + std::to_string(config.max_depth) + " m is not in (0, 100]");
  if (config.pixel_stride < 1 || config.pixel_stride > 64)
    fail("pixel stride " + std::to_string(config.pixel_stride) + " is not in 1..64");
  if (config.ray_stride < 1 || config.ray_stride > 64)
    fail("ray stride " + std::to_string(config.ray_stride) + " is not in 1..64");
  if (!(config.grid.cell_m >= 0.02f && config.grid.cell_m <= 1.0f))
    fail("map cell " + std::to_string(config.grid.cell_m) + " m is not in 0.02..1");
  if (config.grid.size < 8 || config.grid.size > 4096)
    fail("map side " + std::to_string(config.grid.size) + " cells is not in 8..4096");
}

void addMapColumns(Table& table, const MapGrid& grid) {
  table.add(kMapOccupancy, {grid.size, grid.size});
  table.add(kMapBlocked, {blockedWords(grid)});
  table.add(kMapSaliency, {grid.size, grid.size});
  table.add(kMapOrigin);
  table.add(kMapResetRequest);
}

void resetMap(Table& table, int32_t slot, const Pose& start, const MapGrid& grid) {
  COW_ASSERT(table.info(kMapOccupancy.name).elements_per_slot == grid.cells());
  std::span<uint8_t> occupancy = table.slot(kMapOccupancy, slot);
  std::fill(occupancy.begin(), occupancy.end(), static_cast<uint8_t>(MapCell::kUnknown));
  std::span<uint64_t> blocked = table.slot(kMapBlocked, slot);
  std::fill(blocked.begin(), blocked.end(), uint64_t{0});
  std::span<float> saliency = table.slot(kMapSaliency, slot);
  std::fill(saliency.begin(), saliency.end(), 0.0f);
  const float to_centre = (static_cast<float>(grid.size / 2) + 0.5f) * grid.cell_m;
  table.get(kMapOrigin)[static_cast<size_t>(slot)] =
      Vec2f{start.position.x - to_centre, start.position.z - to_centre};
  table.get(kMapResetRequest)[static_cast<size_t>(slot)] = 0;
}

void resetSlotMap(Table& table, int32_t slot) {
  auto occupancy = table.slot(kMapOccupancy, slot);
  std::fill(occupancy.begin(), occupancy.end(), static_cast<uint8_t>(MapCell::kUnknown));
  auto blocked = table.slot(kMapBlocked, slot);
  std::fill(blocked.begin(), blocked.end(), uint64_t{0});
  auto saliency = table.slot(kMapSaliency, slot);
  std::fill(saliency.begin(), saliency.end(), 0.0f);
}

void mappingSystem(const Camera& camera, const MappingConfig& config, Table& table) {
  const Lens lens = lensOf(camera);
  const Disc disc = discOf(config.agent_radius, config.grid);
  const int64_t pixels = static_cast<int64_t>(camera.width) * camera.height;
  const int64_t cells_per_slot = config.grid.cells();
  COW_ASSERT(config.pixel_stride >= 1 && config.ray_stride >= 1);
  COW_ASSERT(table.info(kDepth.name).elements_per_slot == pixels);
  COW_ASSERT(table.info(kMapOccupancy.name).elements_per_slot == cells_per_slot);
  COW_ASSERT(table.info(kMapBlocked.name).elements_per_slot == blockedWords(config.grid));
  COW_ASSERT(table.info(kMapSaliency.name).elements_per_slot == cells_per_slot);
  const bool has_saliency = table.has(kSaliency.name);
  if (has_saliency) COW_ASSERT(table.info(kSaliency.name).elements_per_slot == pixels);

  const int32_t* active = table.has(kActive.name) ? table.get(kActive).data() : nullptr;
  const Pose* poses = table.get(kEstimatedPose).data();
  const Vec2f* origins = table.get(kMapOrigin).data();
  const float* depth = table.get(kDepth).data();
  const float* saliency = has_saliency ? table.get(kSaliency).data() : nullptr;
  uint8_t* occupancy = table.get(kMapOccupancy).data();
  uint64_t* blocked = table.get(kMapBlocked).data();
  float* map_saliency = table.get(kMapSaliency).data();
  int32_t* reset_requests = table.get(kMapResetRequest).data();
  const auto blocked_words = static_cast<size_t>(blockedWords(config.grid));

  // One slot per task: a slot is ~50k pixels, plenty to amortise the scheduling.
  tbb::parallel_for(
      tbb::blocked_range<int32_t>(0, table.capacity(), 1),
      traced([&](const tbb::blocked_range<int32_t>& range) {
        for (int32_t slot = range.begin(); slot < range.end(); ++slot) {
          if (active != nullptr && active[slot] == 0) continue;
          if (reset_requests[slot] != 0) {
            resetSlotMap(table, slot);
            reset_requests[slot] = 0;
          }
          const size_t image = static_cast<size_t>(slot) * pixels;
          const size_t cells = static_cast<size_t>(slot) * cells_per_slot;
          uint64_t* const slot_blocked = blocked + static_cast<size_t>(slot) * blocked_words;
          const SlotMap m{config.grid, occupancy + cells, slot_blocked, map_saliency + cells};
          mapSlot(lens, config, disc, poses[slot], origins[slot], depth + image,
                  saliency != nullptr ? saliency + image : nullptr, m);
        }
      }));
}

int32_t scanColumnCount(const Camera& camera, const MappingConfig& config) {
  return (camera.width + config.ray_stride - 1) / config.ray_stride;
}

float scanColumnSlope(const Camera& camera, const MappingConfig& config, int32_t column) {
  return lensOf(camera).cx(column * config.ray_stride);
}

void scanFrame(const Camera& camera, const MappingConfig& config, const float* depth,
               const float* saliency, std::span<ScanColumn> out) {
  const Lens lens = lensOf(camera);
  COW_ASSERT(static_cast<int32_t>(out.size()) == scanColumnCount(camera, config));
  const auto millimetres = [](float d) {
    return static_cast<uint16_t>(std::clamp(std::lround(d * 1000.0f), 1L, 65535L));
  };
  // Row by row (the image's order), every column's running extremes side by side.
  constexpr size_t kMaxColumns = 8192;  // checkCamera's widest image
  COW_ASSERT(out.size() <= kMaxColumns);
  float obstacles[kMaxColumns], floors[kMaxColumns], best_saliency[kMaxColumns],
      best_at[kMaxColumns];
  const size_t n = out.size();
  std::fill_n(obstacles, n, std::numeric_limits<float>::infinity());
  std::fill_n(floors, n, 0.0f);
  std::fill_n(best_saliency, n, -1.0f);
  std::fill_n(best_at, n, 0.0f);
  for (int32_t py = 0; py < lens.height; ++py) {
    const float slope = lens.cy(py);
    const float* row = depth + static_cast<size_t>(py) * lens.width;
    const float* sal_row =
        saliency != nullptr ? saliency + static_cast<size_t>(py) * lens.width : nullptr;
    for (size_t k = 0; k < n; ++k) {
      const size_t px = k * static_cast<size_t>(config.ray_stride);
      const float d = row[px];
      if (!(d > 0.0f && d <= config.max_depth)) continue;
      const float h = lens.camera_height + slope * d;
      const bool is_floor = std::abs(h) < config.floor_band;
      if (!is_floor && !(h >= config.floor_band && h <= config.ceiling)) continue;
      if (is_floor)
        floors[k] = std::max(floors[k], d);
      else
        obstacles[k] = std::min(obstacles[k], d);
      const float sal = sal_row != nullptr ? sal_row[px] : 0.0f;
      if (sal > best_saliency[k]) {
        best_saliency[k] = sal;
        best_at[k] = d;
      }
    }
  }
  for (size_t k = 0; k < n; ++k) {
    const float obstacle = obstacles[k], floor = floors[k];
    ScanColumn& column = out[k];
    column.obstacle_mm = std::isfinite(obstacle) ? millimetres(obstacle) : 0;
    column.floor_mm = floor > 0.0f ? millimetres(floor) : 0;
    column.saliency_mm = best_saliency[k] > 0.0f ? millimetres(best_at[k]) : 0;
    column.saliency =
        best_saliency[k] > 0.0f
            ? static_cast<uint16_t>(std::lround(std::min(best_saliency[k], 1.0f) * 65535))
            : 0;
  }
}

void fuseScan(const Camera& camera, const MappingConfig& config, std::span<const ScanColumn> scan,
              const Pose& pose, Table& table, int32_t slot) {
  const Lens lens = lensOf(camera);
  const Disc disc = discOf(config.agent_radius, config.grid);
  const SlotMap m{config.grid, table.slot(kMapOccupancy, slot).data(),
                  table.slot(kMapBlocked, slot).data(), table.slot(kMapSaliency, slot).data()};
  const MapView view = viewFrom(pose, table.get(kMapOrigin)[static_cast<size_t>(slot)], m);
  const float au = view.au, av = view.av;
  for (size_t k = 0; k < scan.size(); ++k) {
    const ScanColumn& column = scan[k];
    const float cx = lens.cx(static_cast<int32_t>(k) * config.ray_stride);
    const float du = view.du(cx), dv = view.dv(cx);
    const auto cellAtDepth = [&](uint16_t mm) {
      const float d = static_cast<float>(mm) * 0.001f;
      return cellAt(au + du * d, av + dv * d);
    };
    if (column.floor_mm != 0) {
      const float d = static_cast<float>(column.floor_mm) * 0.001f;
      walkFree(m, au, av, au + du * d, av + dv * d);
    }
    if (column.obstacle_mm != 0) {
      const MapIndex cell = cellAtDepth(column.obstacle_mm);
      if (inMap(m.grid, cell)) markOccupied(m, disc, cell);
    }
    if (column.saliency_mm != 0) {
      const MapIndex cell = cellAtDepth(column.saliency_mm);
      if (inMap(m.grid, cell)) {
        float& cell_saliency = m.saliency[cellOffset(m.grid, cell)];
        cell_saliency = std::max(cell_saliency, static_cast<float>(column.saliency) / 65535.0f);
      }
    }
  }
}

void inflateOccupancy(const MapGrid& grid, std::span<const uint8_t> occupancy, float agent_radius,
                      std::span<uint64_t> blocked) {
  const auto cells = static_cast<size_t>(grid.cells());
  COW_ASSERT(occupancy.size() == cells &&
             blocked.size() == static_cast<size_t>(blockedWords(grid)));
  std::fill(blocked.begin(), blocked.end(), uint64_t{0});
  const Disc disc = discOf(agent_radius, grid);
  for (int32_t row = 0; row < grid.size; ++row)
    for (int32_t col = 0; col < grid.size; ++col)
      if (occupancy[static_cast<size_t>(grid.index(col, row))] ==
          static_cast<uint8_t>(MapCell::kOccupied))
        stampDisc(grid, disc, {row, col}, blocked.data());
}

}  // namespace cow
