#include "systems/mapping.hpp"

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <memory>
#include <optional>
#include <vector>

#include "components/episode.hpp"
#include "components/map.hpp"
#include "components/observation.hpp"
#include "components/odometry.hpp"
#include "components/saliency.hpp"
#include "engine/error.hpp"
#include "engine/rng.hpp"
#include "engine/threads.hpp"
#include "scenes/categories.hpp"
#include "scenes/house_generator.hpp"
#include "scenes/navmesh.hpp"
#include "scenes/scene_builder.hpp"
#include "systems/render.hpp"
#include "tests/support/test_support.hpp"

namespace cow {
namespace {

const MapGrid kGrid;  // the default: 256 x 256 cells of 0.125 m

// A box room, x in [-2, 2], z in [-3, 3], y in [0, 2.5] with a ceiling, and optional boxes.
inline constexpr float kHalfX = 2.0f, kHalfZ = 3.0f, kTop = 2.5f;

void addQuad(Scene& scene, Vec3f a, Vec3f b, Vec3f c, Vec3f d, int32_t instance) {
  const uint32_t first = static_cast<uint32_t>(scene.mesh.positions.size());
  scene.mesh.positions.insert(scene.mesh.positions.end(), {a, b, c, d});
  scene.mesh.uvs.insert(scene.mesh.uvs.end(), {Vec2f{}, Vec2f{}, Vec2f{}, Vec2f{}});
  scene.mesh.triangles.push_back({first, first + 1, first + 2});
  scene.mesh.triangles.push_back({first, first + 2, first + 3});
  for (int k = 0; k < 2; ++k) {
    scene.mesh.triangle_material.push_back(0);
    scene.mesh.triangle_instance.push_back(instance);
  }
  Instance inst;
  inst.id = instance;
  scene.instances.push_back(inst);
}

struct Box {
  Vec3f lo, hi;
};

// Every face of the box, each its own instance.
void addBox(Scene& scene, const Box& b) {
  const Vec3f l = b.lo, h = b.hi;
  auto next = [&] { return static_cast<int32_t>(scene.instances.size()) + 1; };
  addQuad(scene, {l.x, h.y, l.z}, {h.x, h.y, l.z}, {h.x, h.y, h.z}, {l.x, h.y, h.z}, next());
  addQuad(scene, {l.x, l.y, l.z}, {h.x, l.y, l.z}, {h.x, l.y, h.z}, {l.x, l.y, h.z}, next());
  addQuad(scene, {l.x, l.y, l.z}, {h.x, l.y, l.z}, {h.x, h.y, l.z}, {l.x, h.y, l.z}, next());
  addQuad(scene, {l.x, l.y, h.z}, {h.x, l.y, h.z}, {h.x, h.y, h.z}, {l.x, h.y, h.z}, next());
  addQuad(scene, {l.x, l.y, l.z}, {l.x, l.y, h.z}, {l.x, h.y, h.z}, {l.x, h.y, l.z}, next());
  addQuad(scene, {h.x, l.y, l.z}, {h.x, l.y, h.z}, {h.x, h.y, h.z}, {h.x, h.y, l.z}, next());
}

Scene boxRoom(const std::vector<Box>& boxes = {}) {
  Scene scene;
  scene.name = "box-room";
  scene.materials.push_back(Material{"grey", {0.6f, 0.6f, 0.6f}, -1, 1.0f});
  const float x = kHalfX, z = kHalfZ, h = kTop;
  addQuad(scene, {-x, 0, -z}, {x, 0, -z}, {x, 0, z}, {-x, 0, z}, 1);  // floor
  addQuad(scene, {-x, h, -z}, {x, h, -z}, {x, h, z}, {-x, h, z}, 2);  // ceiling
  addQuad(scene, {-x, 0, -z}, {x, 0, -z}, {x, h, -z}, {-x, h, -z}, 3);
  addQuad(scene, {-x, 0, z}, {x, 0, z}, {x, h, z}, {-x, h, z}, 4);
  addQuad(scene, {-x, 0, -z}, {-x, 0, z}, {-x, h, z}, {-x, h, -z}, 5);
  addQuad(scene, {x, 0, -z}, {x, 0, z}, {x, h, z}, {x, h, -z}, 6);
  for (const Box& b : boxes) addBox(scene, b);
  return scene;
}

// The start used by most tests: off the room's axes, so that no wall lies on a cell boundary
// (the walls fall 0.1 - 0.7 of a cell into their cells).
inline constexpr Vec3f kStart{0.3f, 0.0f, -0.4f};

// A table of `capacity` slots with the render, pose and map columns.
struct World {
  Camera camera;
  MappingConfig config;
  Table table;
  explicit World(int32_t capacity, Camera cam = {}, MapGrid grid = kGrid)
      : camera(cam), table(capacity) {
    config.grid = grid;
    addRenderColumns(camera, table);
    table.add(kTruePose);
    table.add(kEstimatedPose);
    table.add(kActive);
    addMapColumns(table, grid);
    for (int32_t s = 0; s < capacity; ++s) table.get(kActive)[s] = 1;
  }
  // Renders slot 0 at `truth` and maps it at `estimate`.
  void observe(const RenderScene& scene, const Pose& truth, const Pose& estimate) {
    table.get(kTruePose)[0] = truth;
    table.get(kEstimatedPose)[0] = estimate;
    const RenderScene* scenes[] = {&scene};
    renderSystem(camera, scenes, table);
    mappingSystem(camera, config, table);
  }
  // Twelve views 30 degrees apart, estimate = truth.
  void spin(const RenderScene& scene, Vec3f at) {
    for (int k = 0; k < 12; ++k) {
      const Pose p{at, degToRad(30.0f * static_cast<float>(k))};
      observe(scene, p, p);
    }
  }
  MapCell cell(int32_t slot, int32_t row, int32_t col) const {
    return static_cast<MapCell>(table.slot(kMapOccupancy, slot)[config.grid.index(col, row)]);
  }
  bool blocked(int32_t slot, int32_t row, int32_t col) const {
    return isBlocked(table.slot(kMapBlocked, slot).data(), config.grid.index(col, row));
  }
  Vec2f origin(int32_t slot) const { return table.get(kMapOrigin)[slot]; }
};

// How a cell's square [x0, x0 + cell] x [z0, z0 + cell] relates to the room: a wall plane
// passes through it (within the room's span), it lies wholly inside, or wholly outside.
enum class Place { kWall, kInside, kOutside };

Place placeOf(Vec2f centre, const MapGrid& grid = kGrid) {
  const float half = 0.5f * grid.cell_m;
  const float lo_x = centre.x - half, hi_x = centre.x + half;
  const float lo_z = centre.y - half, hi_z = centre.y + half;
  const bool overlaps = hi_x > -kHalfX && lo_x < kHalfX && hi_z > -kHalfZ && lo_z < kHalfZ;
  if (!overlaps) return Place::kOutside;
  const bool inside = lo_x > -kHalfX && hi_x < kHalfX && lo_z > -kHalfZ && hi_z < kHalfZ;
  return inside ? Place::kInside : Place::kWall;
}

bool overlapsFootprint(Vec2f centre, const Box& b) {
  const float half = 0.5f * kGrid.cell_m;
  return centre.x + half > b.lo.x && centre.x - half < b.hi.x && centre.y + half > b.lo.z &&
         centre.y - half < b.hi.z;
}

// kMapBlocked's bits as a byte a cell; the bits past the last cell must be clear.
std::vector<uint8_t> blockedCells(std::span<const uint64_t> bits, const MapGrid& g = kGrid) {
  EXPECT_EQ(static_cast<int64_t>(bits.size()), blockedWords(g));
  std::vector<uint8_t> out(static_cast<size_t>(g.cells()));
  for (int32_t i = 0; i < g.cells(); ++i) out[static_cast<size_t>(i)] = isBlocked(bits.data(), i);
  for (int64_t i = g.cells(); i < 64 * blockedWords(g); ++i)
    EXPECT_FALSE(isBlocked(bits.data(), static_cast<int32_t>(i))) << "padding bit " << i;
  return out;
}

// The blocked layer as defined: some occupied cell's centre within `radius` of this one's.
std::vector<uint8_t> bruteForceBlocked(std::span<const uint8_t> occupancy, float radius,
                                       const MapGrid& g = kGrid) {
  std::vector<uint8_t> out(occupancy.size(), 0);
  const int reach = 4;
  for (int r = 0; r < g.size; ++r)
    for (int c = 0; c < g.size; ++c)
      for (int dr = -reach; dr <= reach && !out[g.index(c, r)]; ++dr)
        for (int dc = -reach; dc <= reach; ++dc) {
          const int rr = r + dr, cc = c + dc;
          if (!g.contains(cc, rr)) continue;
          if (occupancy[g.index(cc, rr)] != static_cast<uint8_t>(MapCell::kOccupied)) continue;
          if (std::hypot(dr * g.cell_m, dc * g.cell_m) <= radius) {
            out[g.index(c, r)] = 1;
            break;
          }
        }
  return out;
}

TEST(MappingTest, ResetCentresTheGridOnTheStartAndCellHelpersInvertEachOther) {
  World w(2);
  w.table.slot(kMapOccupancy, 1)[77] = static_cast<uint8_t>(MapCell::kOccupied);
  setBlocked(w.table.slot(kMapBlocked, 1).data(), 77);
  w.table.slot(kMapSaliency, 1)[77] = 0.7f;
  const Pose start{{3.37f, 0.2f, -5.81f}, 1.0f};
  resetMap(w.table, 1, start, kGrid);
  for (uint8_t v : w.table.slot(kMapOccupancy, 1)) ASSERT_EQ(v, 0);
  for (uint64_t v : w.table.slot(kMapBlocked, 1)) ASSERT_EQ(v, 0u);
  for (float v : w.table.slot(kMapSaliency, 1)) ASSERT_EQ(v, 0.0f);

  const Vec2f o = w.origin(1);
  // 32 m a side around the start: the start sits half a cell past the grid's middle.
  EXPECT_NEAR(o.x, 3.37f - 16.0625f, 1e-5f);
  EXPECT_NEAR(o.y, -5.81f - 16.0625f, 1e-5f);
  const MapIndex c = worldToMapIndex(kGrid, o, start.position.x, start.position.z);
  EXPECT_EQ(c.row, 128);
  EXPECT_EQ(c.col, 128);
  const Vec2f centre = cellCentre(kGrid, o, 128, 128);
  EXPECT_NEAR(centre.x, start.position.x, 1e-5f);
  EXPECT_NEAR(centre.y, start.position.z, 1e-5f);
  // Column = +X, row = +Z.
  const MapIndex east = worldToMapIndex(kGrid, o, start.position.x + 1.0f, start.position.z);
  EXPECT_EQ(east.col, 136);
  EXPECT_EQ(east.row, 128);
  const MapIndex south = worldToMapIndex(kGrid, o, start.position.x, start.position.z + 1.0f);
  EXPECT_EQ(south.row, 136);
  for (int32_t r : {0, 5, 200, 255})
    for (int32_t col : {0, 17, 128, 255}) {
      const Vec2f p = cellCentre(kGrid, o, r, col);
      const MapIndex back = worldToMapIndex(kGrid, o, p.x, p.y);
      EXPECT_EQ(back.row, r);
      EXPECT_EQ(back.col, col);
      EXPECT_TRUE(inMap(kGrid, back));
    }
  // Rounds down, also left of the origin.
  const MapIndex below = worldToMapIndex(kGrid, Vec2f{0, 0}, -0.01f, -0.2f);
  EXPECT_EQ(below.col, -1);
  EXPECT_EQ(below.row, -2);
  EXPECT_FALSE(inMap(kGrid, below));
  EXPECT_FALSE(inMap(kGrid, {0, kGrid.size}));
  EXPECT_FALSE(inMap(kGrid, worldToMapIndex(kGrid, o, std::nanf(""), 1e30f)));
}

// A grid of 100 cells: two words of blocked bits, the 28 past the last cell left clear even when
// an occupied cell at the end of the grid stamps its disc.
TEST(MappingTest, BlockedBitsPastTheLastCellStayClear) {
  const MapGrid grid{0.5f, 10};
  std::vector<uint8_t> occupancy(static_cast<size_t>(grid.cells()),
                                 static_cast<uint8_t>(MapCell::kFree));
  for (const int32_t cell : {0, 55, 99}) occupancy[cell] = static_cast<uint8_t>(MapCell::kOccupied);
  std::vector<uint64_t> blocked(static_cast<size_t>(blockedWords(grid)), ~uint64_t{0});
  ASSERT_EQ(blocked.size(), 2u);
  inflateOccupancy(grid, occupancy, 0.6f, blocked);
  const std::vector<uint8_t> cells = blockedCells(blocked, grid);
  EXPECT_EQ(cells, bruteForceBlocked(occupancy, 0.6f, grid));
  EXPECT_EQ(std::count(cells.begin(), cells.end(), 1), 3 + 5 + 3);  // a corner disc, a full one
  EXPECT_TRUE(cells[98] && cells[89] && !cells[88]);
}

// At the default 0.125 m cells and at two other sizes: the map's geometry is the grid's.
TEST(MappingTest, SpinInABoxRoomMapsTheWallsOccupiedTheInsideFreeAndNothingBeyond) {
  const RenderScene room(boxRoom());
  for (const float cell_m : {0.125f, 0.25f, 0.1f}) {
    const MapGrid grid = mapGridFor(cell_m);
    EXPECT_NEAR(static_cast<float>(grid.size) * cell_m, kMapExtentM, cell_m) << cell_m;
    World w(1, Camera{}, grid);
    resetMap(w.table, 0, Pose{kStart, 0}, grid);
    w.spin(room, kStart);
    const Vec2f o = w.origin(0);
    EXPECT_EQ(worldToMapIndex(grid, o, kStart.x, kStart.z).row, grid.size / 2);
    int wall_cells = 0, inside_cells = 0;
    int wrong_wall = 0, wrong_inside = 0, wrong_outside = 0;
    for (int32_t r = 0; r < grid.size; ++r) {
      for (int32_t c = 0; c < grid.size; ++c) {
        const MapCell got = w.cell(0, r, c);
        // The ceiling (2.5 m) is above the 1.3 m limit: it must not show up as occupied.
        switch (placeOf(cellCentre(grid, o, r, c), grid)) {
          case Place::kWall:
            ++wall_cells;
            wrong_wall += got != MapCell::kOccupied;
            break;
          case Place::kInside:
            ++inside_cells;
            wrong_inside += got != MapCell::kFree;
            break;
          case Place::kOutside:
            wrong_outside += got != MapCell::kUnknown;
            break;
        }
      }
    }
    // The room's 4 x 6 m overlap (4 / cell + 1) x (6 / cell + 1) cells (33 x 49 at 0.125 m):
    // its outline crosses the border ring of them.
    const int across = static_cast<int>(std::lround(4.0f / cell_m)) + 1;
    const int along = static_cast<int>(std::lround(6.0f / cell_m)) + 1;
    EXPECT_EQ(wall_cells, 2 * (across + along) - 4) << cell_m;
    EXPECT_EQ(inside_cells, (across - 2) * (along - 2)) << cell_m;
    EXPECT_EQ(wrong_wall, 0) << cell_m;
    EXPECT_EQ(wrong_inside, 0) << cell_m;
    EXPECT_EQ(wrong_outside, 0) << cell_m;

    // Blocked: every cell within the agent radius of an occupied one, incremental = definition.
    const std::vector<uint8_t> expect =
        bruteForceBlocked(w.table.slot(kMapOccupancy, 0), w.config.agent_radius, grid);
    const auto blocked = w.table.slot(kMapBlocked, 0);
    EXPECT_EQ(blockedCells(blocked, grid), expect) << cell_m;
    std::vector<uint64_t> recomputed(blocked.size(), ~uint64_t{0});  // all set: it must clear
    inflateOccupancy(grid, w.table.slot(kMapOccupancy, 0), w.config.agent_radius, recomputed);
    EXPECT_EQ(blockedCells(recomputed, grid), expect) << cell_m;
    // The radius is metres: the cell inside the room's corner, one cell from both walls, is
    // blocked at 0.125 m (0.18 m is the 3x3 block) and 0.1 m, not at 0.25 m (0.72 of a cell).
    const MapIndex corner = worldToMapIndex(grid, o, -kHalfX, -kHalfZ);
    EXPECT_EQ(w.blocked(0, corner.row + 1, corner.col + 1), cell_m < 0.18f) << cell_m;
    EXPECT_FALSE(w.blocked(0, corner.row + 2, corner.col + 2)) << cell_m;
  }
}

// A keyframe's scan folded in again (drift correction's map rebuild) gives the map the frames
// gave, up to what a scan leaves out (obstacles behind a column's nearest one): a spin's twelve
// scans find the same walls and free space, and each column keeps its most salient point.
TEST(MappingTest, ScansFoldedInAgainRebuildTheSpinsMap) {
  const RenderScene room(boxRoom({Box{{0.6f, 0.0f, -2.1f}, {1.1f, 0.5f, -1.6f}}}));
  World frames(1), scans(1);
  resetMap(frames.table, 0, Pose{kStart, 0}, kGrid);
  resetMap(scans.table, 0, Pose{kStart, 0}, kGrid);
  const int32_t columns = scanColumnCount(frames.camera, frames.config);
  EXPECT_EQ(columns, 112);  // 224 pixels, every second column
  std::vector<ScanColumn> scan(static_cast<size_t>(columns));
  for (int k = 0; k < 12; ++k) {
    const Pose p{kStart, degToRad(30.0f * static_cast<float>(k))};
    frames.observe(room, p, p);
    // A salient stripe: pixel column 100 (scan column 50) at rows 150..160.
    std::vector<float> saliency(224 * 224, 0.0f);
    for (int32_t row = 150; row < 160; ++row)
      saliency[static_cast<size_t>(row * 224 + 100)] = 0.25f + 0.01f * row - 1.5f;
    scanFrame(frames.camera, frames.config, frames.table.slot(kDepth, 0).data(), saliency.data(),
              scan);
    EXPECT_NEAR(scan[50].saliency / 65535.0f, 0.34f, 1e-4f);  // row 159's, the largest
    EXPECT_GT(scan[50].saliency_mm, 0);
    EXPECT_EQ(scan[49].saliency, 0);
    fuseScan(scans.camera, scans.config, scan, p, scans.table, 0);
  }
  int32_t occupied = 0, occupied_both = 0, free_cells = 0, free_both = 0, contradictions = 0;
  for (int32_t r = 0; r < kGrid.size; ++r)
    for (int32_t c = 0; c < kGrid.size; ++c) {
      const MapCell a = frames.cell(0, r, c), b = scans.cell(0, r, c);
      occupied += a == MapCell::kOccupied;
      occupied_both += a == MapCell::kOccupied && b == MapCell::kOccupied;
      free_cells += a == MapCell::kFree;
      free_both += a == MapCell::kFree && b == MapCell::kFree;
      // Nothing the scans map is unknown or the opposite in the frames' map, but for the odd
      // cell at an obstacle's edge.
      contradictions += b != MapCell::kUnknown && a != b;
    }
  EXPECT_GT(occupied, 150);
  // A scan keeps a column's nearest obstacle only: the wall seen over the low box is left out.
  EXPECT_GE(occupied_both, occupied * 8 / 10) << occupied_both << " of " << occupied;
  EXPECT_GE(free_both, free_cells * 9 / 10) << free_both << " of " << free_cells;
  EXPECT_LE(contradictions, occupied / 20);
  // Blocked stays the inflation of occupied, as mappingSystem keeps it.
  std::vector<uint64_t> recomputed(static_cast<size_t>(blockedWords(kGrid)));
  inflateOccupancy(kGrid, scans.table.slot(kMapOccupancy, 0), scans.config.agent_radius,
                   recomputed);
  EXPECT_EQ(blockedCells(scans.table.slot(kMapBlocked, 0)), blockedCells(recomputed));
  // The stripe's saliency landed where its pixels look: 0.34 somewhere, nothing above it.
  const auto saliency = scans.table.slot(kMapSaliency, 0);
  EXPECT_NEAR(*std::max_element(saliency.begin(), saliency.end()), 0.34f, 1e-4f);
}

TEST(MappingTest, ABoxIsOccupiedWithABlockedRingAndHighThingsAreIgnored) {
  const Box box{{0.6f, 0.0f, -2.1f}, {1.1f, 0.5f, -1.6f}};
  // A wall cabinet at 1.45 - 2.1 m, above the 1.3 m limit: the agent passes under it.
  const Box high{{-1.5f, 1.45f, -2.5f}, {-1.0f, 2.1f, -2.0f}};
  const RenderScene room(boxRoom({box, high}));
  World w(1);
  resetMap(w.table, 0, Pose{kStart, 0}, kGrid);
  w.spin(room, kStart);
  const Vec2f o = w.origin(0);
  int box_cells = 0, under_high = 0;
  for (int32_t r = 0; r < kGrid.size; ++r) {
    for (int32_t c = 0; c < kGrid.size; ++c) {
      const Vec2f centre = cellCentre(kGrid, o, r, c);
      const MapCell got = w.cell(0, r, c);
      if (overlapsFootprint(centre, box)) {
        ++box_cells;
        EXPECT_EQ(got, MapCell::kOccupied) << r << "," << c;
      } else if (got == MapCell::kOccupied) {
        EXPECT_EQ(placeOf(centre), Place::kWall) << r << "," << c;
      }
      if (overlapsFootprint(centre, high) && placeOf(centre) == Place::kInside) {
        ++under_high;
        EXPECT_EQ(got, MapCell::kFree) << r << "," << c;
      }
    }
  }
  EXPECT_EQ(box_cells, 25);  // 0.5 m = 4 cells, not aligned with the grid: 5 x 5
  EXPECT_EQ(under_high, 25);

  const std::vector<uint8_t> expect =
      bruteForceBlocked(w.table.slot(kMapOccupancy, 0), w.config.agent_radius);
  EXPECT_EQ(blockedCells(w.table.slot(kMapBlocked, 0)), expect);
  // The ring one cell around the box's 5 x 5 cells is blocked; the floor in front of the box
  // (towards the agent, +z) is seen free yet blocked; two cells out nothing is blocked.
  const MapIndex lo = worldToMapIndex(kGrid, o, box.lo.x, box.lo.z),
                 hi = worldToMapIndex(kGrid, o, box.hi.x, box.hi.z);
  ASSERT_EQ(hi.row - lo.row, 4);
  ASSERT_EQ(hi.col - lo.col, 4);
  for (int32_t r = lo.row - 2; r <= hi.row + 2; ++r) {
    for (int32_t c = lo.col - 2; c <= hi.col + 2; ++c) {
      const int32_t ring = std::max({lo.row - r, r - hi.row, lo.col - c, c - hi.col});
      if (ring == 1) {
        EXPECT_TRUE(w.blocked(0, r, c)) << r << "," << c;
      } else if (ring == 2) {
        EXPECT_FALSE(w.blocked(0, r, c)) << r << "," << c;
      }
    }
  }
  for (int32_t c = lo.col - 1; c <= hi.col + 1; ++c) {
    EXPECT_EQ(w.cell(0, hi.row + 1, c), MapCell::kFree) << c;
    EXPECT_TRUE(w.blocked(0, hi.row + 1, c)) << c;
  }
  // The floor hidden behind the box (-z) stays unknown.
  EXPECT_EQ(w.cell(0, lo.row - 1, (lo.col + hi.col) / 2), MapCell::kUnknown);
}

TEST(MappingTest, OccupiedCellsStayOccupiedWhenLaterSeenFree) {
  const Box box{{0.6f, 0.0f, -2.1f}, {1.1f, 0.5f, -1.6f}};
  const RenderScene with_box(boxRoom({box})), without_box(boxRoom());
  World w(1);
  resetMap(w.table, 0, Pose{kStart, 0}, kGrid);
  const Pose view{kStart, degToRad(-10.0f)};  // the box is ahead, a little to the right
  w.observe(with_box, view, view);
  const Vec2f o = w.origin(0);
  const MapIndex lo = worldToMapIndex(kGrid, o, box.lo.x, box.lo.z);
  const MapIndex hi = worldToMapIndex(kGrid, o, box.hi.x, box.hi.z);
  std::vector<MapIndex> box_cells;
  for (int32_t r = lo.row; r <= hi.row; ++r)
    for (int32_t c = lo.col; c <= hi.col; ++c)
      if (w.cell(0, r, c) == MapCell::kOccupied) box_cells.push_back({r, c});
  EXPECT_GE(box_cells.size(), 15u);  // of the 5 x 5 cells under it; the far edge is grazed
  // The box is gone: its floor is now in view, yet the cells keep their obstacle (CoW's rule).
  w.observe(without_box, view, view);
  for (const MapIndex& c : box_cells)
    EXPECT_EQ(w.cell(0, c.row, c.col), MapCell::kOccupied) << c.row << "," << c.col;
  // Behind the box the floor was hidden (unknown) and is now free.
  EXPECT_EQ(w.cell(0, lo.row - 1, (lo.col + hi.col) / 2), MapCell::kFree);
}

// A policy's reset request: mapping forgets the map (the box's cells too) before folding in the
// next frame, keeps the origin, and clears the request; without one the box's cells stay.
TEST(MappingTest, AResetRequestClearsTheMapBeforeTheNextFrame) {
  const Box box{{0.6f, 0.0f, -2.1f}, {1.1f, 0.5f, -1.6f}};
  const RenderScene with_box(boxRoom({box})), without_box(boxRoom());
  World w(1);
  resetMap(w.table, 0, Pose{kStart, 0}, kGrid);
  const Pose view{kStart, degToRad(-10.0f)};
  w.observe(with_box, view, view);
  const Vec2f origin = w.origin(0);
  const MapIndex centre = worldToMapIndex(kGrid, origin, 0.85f, -1.85f);
  ASSERT_EQ(w.cell(0, centre.row, centre.col), MapCell::kOccupied);
  w.table.get(kMapResetRequest)[0] = 1;
  w.observe(without_box, view, view);
  EXPECT_EQ(w.table.get(kMapResetRequest)[0], 0);
  EXPECT_EQ(w.origin(0).x, origin.x);
  EXPECT_EQ(w.origin(0).y, origin.y);
  EXPECT_EQ(w.cell(0, centre.row, centre.col), MapCell::kFree) << "the box is forgotten";
  EXPECT_FALSE(w.blocked(0, centre.row, centre.col));
  // The frame after the reset is folded in: the room's walls are there again.
  int32_t occupied = 0;
  for (const uint8_t v : w.table.slot(kMapOccupancy, 0))
    occupied += v == static_cast<uint8_t>(MapCell::kOccupied);
  EXPECT_GT(occupied, 20);
}

TEST(MappingTest, SaliencyIsTheLargestSeenPerCell) {
  const RenderScene room(boxRoom());
  World w(1);
  w.table.add(kSaliency, {w.camera.height, w.camera.width});
  const int32_t width = w.camera.width;
  // Yaw 0 looks along -z with +x to the right: the left half of the image is x < agent x.
  auto saliency = w.table.slot(kSaliency, 0);
  for (size_t i = 0; i < saliency.size(); ++i)
    saliency[i] = static_cast<int32_t>(i) % width < width / 2 ? 1.0f : 0.2f;
  resetMap(w.table, 0, Pose{kStart, 0}, kGrid);
  const Pose view{kStart, 0};
  w.observe(room, view, view);

  const Vec2f o = w.origin(0);
  auto count = [&](float left_value, float right_value) {
    int left = 0, right = 0;
    const auto map = w.table.slot(kMapSaliency, 0);
    for (int32_t r = 0; r < kGrid.size; ++r) {
      for (int32_t c = 0; c < kGrid.size; ++c) {
        const float v = map[r * kGrid.size + c];
        if (v == 0.0f) continue;
        EXPECT_NE(w.cell(0, r, c), MapCell::kUnknown);
        const float x = cellCentre(kGrid, o, r, c).x;
        if (x < kStart.x - kGrid.cell_m) {
          EXPECT_EQ(v, left_value) << r << "," << c;
          ++left;
        } else if (x > kStart.x + kGrid.cell_m) {
          EXPECT_EQ(v, right_value) << r << "," << c;
          ++right;
        }
      }
    }
    EXPECT_GT(left, 100);
    EXPECT_GT(right, 100);
  };
  count(1.0f, 0.2f);
  // A second frame of 0.5 everywhere: the max keeps 1.0 and raises 0.2 to 0.5.
  std::fill(saliency.begin(), saliency.end(), 0.5f);
  w.observe(room, view, view);
  count(1.0f, 0.5f);
}

TEST(MappingTest, AnEstimatedPoseOffByOneMetreShiftsTheMapByEightCells) {
  const RenderScene room(boxRoom({Box{{0.6f, 0.0f, -2.1f}, {1.1f, 0.5f, -1.6f}}}));
  const Pose truth{kStart, degToRad(20.0f)};
  Pose off = truth;
  off.position = off.position + Vec3f{1.0f, 0.0f, -1.0f};  // 8 columns right, 8 rows up
  World exact(1), shifted(1);
  resetMap(exact.table, 0, truth, kGrid);
  resetMap(shifted.table, 0, truth, kGrid);  // same origin: only the estimate differs
  for (int k = 0; k < 3; ++k) {
    const Pose t{truth.position, truth.yaw + degToRad(30.0f * k)};
    Pose e = t;
    e.position = off.position;
    exact.observe(room, t, t);
    shifted.observe(room, t, e);
  }
  int known = 0, mismatched = 0, unshifted_mismatched = 0;
  for (int32_t r = 8; r < kGrid.size; ++r) {
    for (int32_t c = 0; c + 8 < kGrid.size; ++c) {
      const MapCell a = exact.cell(0, r, c);
      known += a != MapCell::kUnknown;
      mismatched += a != shifted.cell(0, r - 8, c + 8);
      unshifted_mismatched += a != shifted.cell(0, r, c);
    }
  }
  EXPECT_GT(known, 500);
  // Float rounding of points that fall on a cell boundary may flip a handful of cells.
  EXPECT_LE(mismatched, 3) << "of " << known;
  EXPECT_GT(unshifted_mismatched, known / 2);
}

TEST(MappingTest, DepthBeyondTheRangeAndMissesAreIgnored) {
  const RenderScene room(boxRoom());
  World w(1);
  w.config.max_depth = 1.5f;
  resetMap(w.table, 0, Pose{kStart, 0}, kGrid);
  w.spin(room, kStart);
  // Every known cell is within the range's reach along a ray at the image edge (cx = 1).
  const Vec2f o = w.origin(0);
  int known = 0;
  for (int32_t r = 0; r < kGrid.size; ++r)
    for (int32_t c = 0; c < kGrid.size; ++c) {
      if (w.cell(0, r, c) == MapCell::kUnknown) continue;
      ++known;
      const Vec2f p = cellCentre(kGrid, o, r, c);
      const float dist = std::hypot(p.x - kStart.x, p.y - kStart.z);
      EXPECT_LE(dist, 1.5f * std::sqrt(2.0f) + kGrid.cell_m) << r << "," << c;
    }
  EXPECT_GT(known, 100);

  // A frame that sees nothing: only the agent's own cell becomes free.
  World empty(1);
  resetMap(empty.table, 0, Pose{kStart, 0}, kGrid);
  auto depth = empty.table.slot(kDepth, 0);
  std::fill(depth.begin(), depth.end(), 0.0f);
  empty.table.get(kEstimatedPose)[0] = Pose{kStart, 0};
  mappingSystem(empty.camera, empty.config, empty.table);
  int free_cells = 0;
  for (uint8_t v : empty.table.slot(kMapOccupancy, 0))
    free_cells += v == static_cast<uint8_t>(MapCell::kFree);
  EXPECT_EQ(free_cells, 1);
  EXPECT_EQ(empty.cell(0, 128, 128), MapCell::kFree);
}

TEST(MappingTest, StridesStillFindTheWalls) {
  const RenderScene room(boxRoom());
  World w(1);
  w.config.pixel_stride = 2;
  w.config.ray_stride = 4;
  resetMap(w.table, 0, Pose{kStart, 0}, kGrid);
  w.spin(room, kStart);
  const Vec2f o = w.origin(0);
  int wall = 0, wall_found = 0, inside = 0, inside_free = 0, wrong = 0;
  for (int32_t r = 0; r < kGrid.size; ++r)
    for (int32_t c = 0; c < kGrid.size; ++c) {
      const MapCell got = w.cell(0, r, c);
      const Place place = placeOf(cellCentre(kGrid, o, r, c));
      if (place == Place::kWall) {
        ++wall;
        wall_found += got == MapCell::kOccupied;
      } else if (place == Place::kInside) {
        ++inside;
        inside_free += got == MapCell::kFree;
        wrong += got == MapCell::kOccupied;
      } else {
        wrong += got != MapCell::kUnknown;
      }
    }
  EXPECT_EQ(wrong, 0);
  EXPECT_GE(wall_found, wall * 95 / 100);
  EXPECT_GE(inside_free, inside * 95 / 100);
}

Pose poseNumber(int k) {
  return Pose{{-1.5f + 0.37f * k, 0.0f, -2.0f + 0.55f * k}, 0.9f * k - 2.0f};
}

TEST(MappingTest, SystemOutputDoesNotDependOnThreadsOrBatchAndSkipsInactiveSlots) {
  const RenderScene room(boxRoom({Box{{0.6f, 0.0f, -2.1f}, {1.1f, 0.5f, -1.6f}}}));
  const RenderScene* scenes[] = {&room};
  auto run = [&](World& w, int threads) {
    for (int32_t s = 0; s < w.table.capacity(); ++s) resetMap(w.table, s, poseNumber(s), kGrid);
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, threads);
    for (int k = 0; k < 3; ++k) {
      for (int32_t s = 0; s < w.table.capacity(); ++s) {
        Pose p = poseNumber(s);
        p.yaw += degToRad(30.0f * k);
        w.table.get(kTruePose)[s] = p;
        w.table.get(kEstimatedPose)[s] = p;
      }
      renderSystem(w.camera, scenes, w.table);
      mappingSystem(w.camera, w.config, w.table);
    }
  };
  World one(7), two(7);
  run(one, 1);
  run(two, 2);
  auto same = [](auto a, auto b) {
    return a.size() == b.size() && std::equal(a.begin(), a.end(), b.begin());
  };
  EXPECT_TRUE(same(one.table.get(kMapOccupancy), two.table.get(kMapOccupancy)));
  EXPECT_TRUE(same(one.table.get(kMapBlocked), two.table.get(kMapBlocked)));
  EXPECT_TRUE(same(one.table.get(kMapSaliency), two.table.get(kMapSaliency)));

  // Slot 5 mapped alone: its slot-0 layers equal slot 5 of the batch.
  World alone(1);
  resetMap(alone.table, 0, poseNumber(5), kGrid);
  for (int k = 0; k < 3; ++k) {
    Pose p = poseNumber(5);
    p.yaw += degToRad(30.0f * k);
    alone.observe(room, p, p);
  }
  EXPECT_TRUE(same(alone.table.slot(kMapOccupancy, 0), two.table.slot(kMapOccupancy, 5)));
  EXPECT_TRUE(same(alone.table.slot(kMapBlocked, 0), two.table.slot(kMapBlocked, 5)));

  // An inactive slot's map is left as it was.
  World w(2);
  resetMap(w.table, 0, poseNumber(0), kGrid);
  resetMap(w.table, 1, poseNumber(1), kGrid);
  w.table.get(kActive)[1] = 0;
  w.table.get(kTruePose)[1] = w.table.get(kEstimatedPose)[1] = poseNumber(1);
  w.observe(room, poseNumber(0), poseNumber(0));
  for (uint8_t v : w.table.slot(kMapOccupancy, 1)) ASSERT_EQ(v, 0);
  int known = 0;
  for (uint8_t v : w.table.slot(kMapOccupancy, 0)) known += v != 0;
  EXPECT_GT(known, 100);
}

TEST(MappingTest, BadConfigsRaiseOneError) {
  EXPECT_NO_THROW(checkMappingConfig(MappingConfig{}));
  auto bad = [](auto edit) {
    MappingConfig c;
    edit(c);
    EXPECT_THROW(checkMappingConfig(c), Error);
    try {
      checkMappingConfig(c);
    } catch (const Error& e) {
      EXPECT_EQ(e.where(), "mapping");
    }
  };
  bad([](MappingConfig& c) { c.floor_band = 0; });
  bad([](MappingConfig& c) { c.ceiling = 0.05f; });
  bad([](MappingConfig& c) { c.agent_radius = -0.1f; });
  bad([](MappingConfig& c) { c.agent_radius = 5.0f; });
  bad([](MappingConfig& c) { c.max_depth = std::nanf(""); });
  bad([](MappingConfig& c) { c.max_depth = 1000.0f; });
  bad([](MappingConfig& c) { c.pixel_stride = 0; });
  bad([](MappingConfig& c) { c.ray_stride = 100; });
  bad([](MappingConfig& c) { c.grid.cell_m = 0.0f; });
  bad([](MappingConfig& c) { c.grid.cell_m = std::nanf(""); });
  bad([](MappingConfig& c) { c.grid.size = 4; });
}

// A generated house with its navmesh and BVH, built once for the tests below.
struct House {
  Scene scene;
  NavMesh navmesh;
  RenderScene render;
  static const House& get() {
    static const std::unique_ptr<House> house = [] {
      const Catalog catalog = testing::testCatalog();
      const HouseSpec spec =
          generateHouse(catalog, CategoryTable::load(), "habitat-like", "val", 0);
      Scene scene = buildScene(spec, catalog);
      NavMesh navmesh = NavMesh::build(scene);
      RenderScene render(scene);
      return std::unique_ptr<House>(
          new House{std::move(scene), std::move(navmesh), std::move(render)});
    }();
    return *house;
  }
};

std::vector<Vec3f> navigablePoints(const NavMesh& navmesh, int32_t count, uint64_t seed) {
  NavQuery query(navmesh);
  Rng rng(seed);
  std::vector<Vec3f> points;
  while (static_cast<int32_t>(points.size()) < count) {
    const std::optional<Vec3f> p =
        query.randomPoint([&] { return rng.uniformFloat(); }, navmesh.largestIsland());
    if (!p) break;
    points.push_back(*p);
  }
  return points;
}

TEST(MappingHouse, A360SpinAgreesWithTheNavmesh) {
  const House& house = House::get();
  NavQuery query(house.navmesh);
  const std::vector<Vec3f> starts = navigablePoints(house.navmesh, 3, 2024);
  ASSERT_EQ(starts.size(), 3u);
  // A free cell is right when its centre is navigable or within 0.25 m of the navmesh (which
  // keeps 0.2 m off every obstacle); an occupied cell is right when its centre is not navigable.
  const float slack = 0.25f;
  for (size_t k = 0; k < starts.size(); ++k) {
    const Vec3f start = starts[k];
    World w(1);
    resetMap(w.table, 0, Pose{start, 0}, kGrid);
    w.spin(house.render, start);
    const Vec2f o = w.origin(0);
    int free_cells = 0, free_right = 0, occupied = 0, occupied_right = 0;
    for (int32_t r = 0; r < kGrid.size; ++r) {
      for (int32_t c = 0; c < kGrid.size; ++c) {
        const MapCell got = w.cell(0, r, c);
        if (got == MapCell::kUnknown) continue;
        const Vec2f p = cellCentre(kGrid, o, r, c);
        const Vec3f at{p.x, start.y, p.y};
        if (got == MapCell::kFree) {
          ++free_cells;
          bool right = query.isNavigable(at);
          if (!right) {
            const std::optional<Vec3f> near = query.snap(at, {slack, 0.5f, slack});
            right = near && std::hypot(near->x - at.x, near->z - at.z) <= slack;
          }
          free_right += right;
        } else {
          ++occupied;
          occupied_right += !query.isNavigable(at);
        }
      }
    }
    const int seen = free_cells + occupied;
    const double agreement = static_cast<double>(free_right + occupied_right) / seen;
    std::printf(
        "[ mapping ] house val/0 start %zu: %d free (%.1f%% agree), %d occupied (%.1f%% agree), "
        "agreement %.2f%%\n",
        k, free_cells, 100.0 * free_right / std::max(free_cells, 1), occupied,
        100.0 * occupied_right / std::max(occupied, 1), 100.0 * agreement);
    EXPECT_GT(free_cells, 100) << k;
    EXPECT_GT(occupied, 20) << k;
    EXPECT_GE(agreement, 0.95) << k;
  }
}

}  // namespace
}  // namespace cow
