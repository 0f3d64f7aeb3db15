// Where the agent can stand and how far apart two points are on foot: a Recast/Detour navmesh
// built from a Scene, its islands (connected components), and geodesic queries on it.
#pragma once

#include <cstdint>
#include <limits>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "engine/math.hpp"
#include "scenes/scene.hpp"

class dtNavMesh;
class dtNavMeshQuery;
class dtQueryFilter;

namespace cow {

// Build settings, world units (metres, degrees). Recast works on a voxel grid, so the agent's
// radius, height and climb are rounded to whole cells: the radius and height up (the navmesh
// keeps ceil(radius / cell_size) cells, 0.20 m with the defaults, away from every obstacle),
// the climb down. An obstacle face lying exactly on a cell boundary may take the next cell as
// well (float rounding), so a wall's clearance is erosionRadius() plus up to one cell.
struct NavMeshParams {
  float agent_radius = 0.18f;  // LoCoBot body
  float agent_height = 0.88f;  // free height needed above the floor
  float max_climb = 0.10f;     // a LoCoBot climbs no furniture
  float max_slope_deg = 40.0f;
  float cell_size = 0.05f;    // XZ voxel size
  float cell_height = 0.05f;  // Y voxel size
  // Only triangles of "floor" instances can be stood on; every other surface is an obstacle.
  // This keeps table tops and beds out of the navmesh. When false, or when the scene labels no
  // instance "floor" (a GLB scan without annotations), any upward surface flatter than
  // max_slope_deg is walkable (Recast's usual rule).
  bool floor_only = true;
  // Isolated patches smaller than this are dropped (the inside of a closed box, a strip behind
  // a sofa); square metres.
  float min_island_area = 1.0f;
  float merge_region_area = 1.0f;     // small regions merged into neighbours, square metres
  float max_edge_error = 1.3f;        // contour simplification, in cells
  float max_edge_length = 12.0f;      // metres, 0 = unlimited
  float detail_sample_distance = 6;   // in cells
  float detail_sample_max_error = 1;  // in cell heights
};

inline constexpr int32_t kAnyIsland = -1;
inline constexpr float kUnreachable = std::numeric_limits<float>::infinity();

// A navmesh built once per scene and then read-only: share it between threads. Queries go
// through NavQuery, one per thread.
class NavMesh {
 public:
  // Throws cow::Error naming the scene when its geometry yields no navigable surface or Recast
  // fails (the failing rcX function is logged as a warning first).
  static NavMesh build(const Scene& scene, const NavMeshParams& params = {});

  ~NavMesh();
  NavMesh(NavMesh&&) noexcept;
  NavMesh& operator=(NavMesh&&) noexcept;

  const NavMeshParams& params() const;
  float erosionRadius() const;  // metres actually kept clear of obstacles (whole cells)
  double buildSeconds() const;  // wall time of build()

  int32_t polygonCount() const;
  // Islands: connected components of the polygon graph, numbered 0.. by decreasing area.
  int32_t islandCount() const;
  int32_t islandOfPolygon(int32_t polygon) const;
  float islandArea(int32_t island) const;  // square metres
  int32_t largestIsland() const;           // -1 for an empty mesh
  float navigableArea() const;             // square metres, all islands

  // The Detour mesh itself (one tile), for debug drawing and tools; read-only.
  const dtNavMesh* detour() const;
  // Every polygon's outline seen from above, (x, z) metres, in polygon order; for drawing the
  // walkable area on a map.
  std::vector<std::vector<Vec2f>> polygonOutlines() const;

 private:
  friend class NavQuery;
  struct Impl;
  explicit NavMesh(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

// Queries on one NavMesh. dtNavMeshQuery keeps a search node pool and this object keeps path
// scratch buffers, so a NavQuery is NOT thread-safe: make one per thread (construction
// allocates; the queries themselves do not, except growing a caller's path vector). The
// NavMesh must outlive it (moving the NavMesh is fine).
class NavQuery {
 public:
  // Snap search box half extents (x, y, z), metres.
  static constexpr Vec3f kSnapExtents{0.5f, 1.0f, 0.5f};

  explicit NavQuery(const NavMesh& mesh);
  ~NavQuery();
  NavQuery(NavQuery&&) noexcept;
  NavQuery& operator=(NavQuery&&) noexcept;

  // Nearest point of the navmesh within the box `point +- half_extents`.
  std::optional<Vec3f> snap(Vec3f point, Vec3f half_extents = kSnapExtents);
  // True when the navmesh lies right under (or over) `point`: X/Z inside one of its polygons,
  // height within max_y_delta.
  bool isNavigable(Vec3f point, float max_y_delta = 0.5f) {
    return polygonAt(point, max_y_delta) >= 0;
  }
  // The polygon isNavigable finds under `point`, -1 when there is none.
  int32_t polygonAt(Vec3f point, float max_y_delta = 0.5f);
  // Island of the polygon `snap(point)` lands on, -1 when nothing is within the snap box.
  int32_t islandOf(Vec3f point, Vec3f half_extents = kSnapExtents);

  // Shortest walking distance from a to b (both snapped first), as habitat-sim computes it:
  // findPath then findStraightPath, summing the segments. kUnreachable (+inf) when either end
  // is off the mesh or they lie on different islands. When `path` is given it receives the
  // straight-path corners from snapped a to snapped b (cleared when unreachable).
  float geodesicDistance(Vec3f a, Vec3f b, std::vector<Vec3f>* path = nullptr);
  // The shortest of the geodesic distances from a to each goal (every instance of a goal
  // category, say); kUnreachable when none can be reached or `goals` is empty.
  float geodesicDistanceToAny(Vec3f a, std::span<const Vec3f> goals);

  // Area-weighted uniform point on `island` (kAnyIsland: the whole mesh), from three draws of
  // `uniform` in [0, 1); the same draws give the same point. nullopt for an empty island.
  template <class Uniform>
  std::optional<Vec3f> randomPoint(Uniform&& uniform, int32_t island = kAnyIsland) {
    const float u0 = uniform();
    const float u1 = uniform();
    const float u2 = uniform();
    return pointFromUniforms(u0, u1, u2, island);
  }
  // The point randomPoint makes from its three draws: u0 picks a triangle by area, (u1, u2)
  // a uniform point in it.
  std::optional<Vec3f> pointFromUniforms(float u0, float u1, float u2, int32_t island = kAnyIsland);

  // One step of the agent: slides from `from` toward `to` along the navmesh boundary
  // (dtNavMeshQuery::moveAlongSurface). `collided` when the result misses `to` by more than
  // 1 mm in X/Z. A `from` off the mesh stays where it is, collided.
  struct Move {
    Vec3f position;
    bool collided = false;
  };
  Move moveAlongSurface(Vec3f from, Vec3f to);

 private:
  const NavMesh::Impl* mesh_ = nullptr;
  struct QueryDeleter {
    void operator()(dtNavMeshQuery* query) const;
  };
  std::unique_ptr<dtNavMeshQuery, QueryDeleter> query_;
  std::unique_ptr<dtQueryFilter> filter_;
  std::vector<uint32_t> path_polys_;  // [Size: polygonCount], findPath output (dtPolyRef)
  std::vector<float> straight_path_;  // [Size: 3 * (polygonCount + 2)], findStraightPath output
};

// Whether every room of a house can be walked to. Each room's polygon is sampled on a grid at
// floor height (y = 0); a room is reachable when some of its navigable samples lie on the
// common island: the island touched by the most rooms (ties: the larger one).
struct RoomReachability {
  int32_t room = -1;         // index into Scene::rooms
  float navigable_area = 0;  // square metres of navigable samples inside the room
  int32_t island = -1;       // island holding most of them, -1 when none is navigable
  bool reachable = false;
};
struct RoomsReachability {
  int32_t common_island = -1;
  std::vector<RoomReachability> rooms;  // [Size: Scene::rooms], same order
  bool allReachable() const;
};
RoomsReachability roomsReachable(const Scene& scene, const NavMesh& mesh, float sample_step = 0.1f);

}  // namespace cow
