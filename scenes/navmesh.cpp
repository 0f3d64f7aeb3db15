#include "scenes/navmesh.hpp"

#include <DetourNavMesh.h>
#include <DetourNavMeshBuilder.h>
#include <DetourNavMeshQuery.h>
#include <Recast.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numeric>
#include <string>
#include <utility>

#include "engine/error.hpp"
#include "engine/log.hpp"
#include "scenes/polygon.hpp"

namespace cow {

static_assert(sizeof(dtPolyRef) == sizeof(uint32_t), "NavQuery's path buffer holds 32-bit refs");
static_assert(sizeof(Vec3f) == 3 * sizeof(float), "positions are passed to Recast as floats");

namespace {

// Recast reports through a context; its messages already start with the function's name
// ("rcBuildPolyMesh: Too many vertices"), so they go to the run log as they are.
class BuildContext : public rcContext {
 public:
  explicit BuildContext(const std::string& scene) : rcContext(true), scene_(scene) {}

  // Logs and throws when a Recast step returned false.
  void check(bool ok, const char* function) {
    if (ok) return;
    logWarning(scene_ + ": navmesh: " + function + " failed");
    throw Error(scene_, std::string("navmesh: ") + function + " failed");
  }

 protected:
  void doLog(const rcLogCategory category, const char* msg, const int len) override {
    if (category == RC_LOG_PROGRESS) return;
    logWarning(scene_ + ": navmesh: " + std::string(msg, static_cast<size_t>(len)));
  }

 private:
  std::string scene_;
};

struct HeightfieldFree {
  void operator()(rcHeightfield* p) const { rcFreeHeightField(p); }
};
struct CompactHeightfieldFree {
  void operator()(rcCompactHeightfield* p) const { rcFreeCompactHeightfield(p); }
};
struct ContourSetFree {
  void operator()(rcContourSet* p) const { rcFreeContourSet(p); }
};
struct PolyMeshFree {
  void operator()(rcPolyMesh* p) const { rcFreePolyMesh(p); }
};
struct PolyMeshDetailFree {
  void operator()(rcPolyMeshDetail* p) const { rcFreePolyMeshDetail(p); }
};
struct DetourMeshFree {
  void operator()(dtNavMesh* p) const { dtFreeNavMesh(p); }
};

constexpr unsigned short kWalkableFlag = 1;
// Half extents of the box polygonAt searches: the point must be over a polygon anyway.
constexpr float kOverPolyExtent = 0.01f;
constexpr float kCollisionTolerance = 1e-3f;  // metres, X/Z
constexpr int kMaxVisited = 16;               // a 0.25 m step crosses a handful of polygons

const float* data(const Vec3f& v) { return &v.x; }
float* data(Vec3f& v) { return &v.x; }

float triangleArea(Vec3f a, Vec3f b, Vec3f c) { return 0.5f * length(cross(b - a, c - a)); }

// Whole cells, with a little slack so that 0.18 / 0.045 stays 4 despite rounding.
int cellsUp(float metres, float cell) { return static_cast<int>(std::ceil(metres / cell - 1e-3f)); }
int cellsDown(float metres, float cell) {
  return static_cast<int>(std::floor(metres / cell + 1e-3f));
}

void checkParams(const NavMeshParams& p) {
  const auto positive = [](float v, const char* name) {
    if (!(v > 0) || !std::isfinite(v)) throw Error("navmesh", std::string(name) + " must be > 0");
  };
  positive(p.cell_size, "cell_size");
  positive(p.cell_height, "cell_height");
  positive(p.agent_height, "agent_height");
  if (!(p.agent_radius >= 0)) throw Error("navmesh", "agent_radius must be >= 0");
  if (!(p.max_climb >= 0)) throw Error("navmesh", "max_climb must be >= 0");
  if (!(p.max_slope_deg >= 0 && p.max_slope_deg < 90))
    throw Error("navmesh", "max_slope_deg must be in [0, 90)");
}

// A fan triangle of one polygon, for area-weighted sampling.
struct SampleTriangle {
  Vec3f a, b, c;
  dtPolyRef ref = 0;
};

}  // namespace

struct NavMesh::Impl {
  NavMeshParams params;
  float erosion = 0;
  double seconds = 0;
  std::unique_ptr<dtNavMesh, DetourMeshFree> nav;
  int32_t polygon_count = 0;
  std::vector<int32_t> poly_island;  // [Size: polygon_count]
  std::vector<float> island_area;    // [Size: islands], decreasing
  float total_area = 0;
  // Fan triangles of every polygon grouped by island (island 0 first); island i owns
  // triangles [island_begin[i], island_begin[i + 1]).
  std::vector<SampleTriangle> triangles;
  std::vector<double> cumulative_area;  // [Size: triangles], running sum over that order
  std::vector<int32_t> island_begin;    // [Size: islands + 1]

  int32_t polyIndex(dtPolyRef ref) const {
    return static_cast<int32_t>(nav->decodePolyIdPoly(ref));
  }
  void buildIslands();
};

// Connected components of the polygon graph through the tile's links, renumbered by
// decreasing area so that island 0 is the largest.
void NavMesh::Impl::buildIslands() {
  const dtNavMesh* mesh = nav.get();
  const dtMeshTile* tile = mesh->getTile(0);
  polygon_count = tile->header->polyCount;
  const dtPolyRef base = mesh->getPolyRefBase(tile);

  std::vector<int32_t> component(static_cast<size_t>(polygon_count), -1);
  std::vector<int32_t> stack;
  std::vector<float> poly_area(static_cast<size_t>(polygon_count), 0.0f);
  std::vector<float> component_area;
  for (int32_t i = 0; i < polygon_count; ++i) {
    const dtPoly& poly = tile->polys[i];
    for (int k = 2; k < poly.vertCount; ++k) {
      const auto vertex = [&](int v) {
        const float* p = &tile->verts[poly.verts[v] * 3];
        return Vec3f{p[0], p[1], p[2]};
      };
      poly_area[i] += triangleArea(vertex(0), vertex(k - 1), vertex(k));
    }
  }
  for (int32_t seed = 0; seed < polygon_count; ++seed) {
    if (component[seed] >= 0) continue;
    const int32_t id = static_cast<int32_t>(component_area.size());
    component_area.push_back(0);
    component[seed] = id;
    stack.push_back(seed);
    while (!stack.empty()) {
      const int32_t p = stack.back();
      stack.pop_back();
      component_area[id] += poly_area[p];
      for (unsigned int l = tile->polys[p].firstLink; l != DT_NULL_LINK; l = tile->links[l].next) {
        const dtPolyRef ref = tile->links[l].ref;
        if (ref == 0) continue;
        const int32_t q = polyIndex(ref);
        if (q < 0 || q >= polygon_count || component[q] >= 0) continue;
        component[q] = id;
        stack.push_back(q);
      }
    }
  }

  const int32_t islands = static_cast<int32_t>(component_area.size());
  std::vector<int32_t> order(static_cast<size_t>(islands));
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(),
                   [&](int32_t a, int32_t b) { return component_area[a] > component_area[b]; });
  std::vector<int32_t> rank(static_cast<size_t>(islands));
  island_area.resize(static_cast<size_t>(islands));
  for (int32_t r = 0; r < islands; ++r) {
    rank[order[r]] = r;
    island_area[r] = component_area[order[r]];
  }
  poly_island.resize(static_cast<size_t>(polygon_count));
  for (int32_t i = 0; i < polygon_count; ++i) poly_island[i] = rank[component[i]];
  total_area = std::accumulate(island_area.begin(), island_area.end(), 0.0f);

  std::vector<int32_t> by_island(static_cast<size_t>(polygon_count));
  std::iota(by_island.begin(), by_island.end(), 0);
  std::stable_sort(by_island.begin(), by_island.end(),
                   [&](int32_t a, int32_t b) { return poly_island[a] < poly_island[b]; });
  island_begin.assign(static_cast<size_t>(islands) + 1, 0);
  double sum = 0;
  for (const int32_t i : by_island) {
    const dtPoly& poly = tile->polys[i];
    const auto vertex = [&](int v) {
      const float* p = &tile->verts[poly.verts[v] * 3];
      return Vec3f{p[0], p[1], p[2]};
    };
    for (int k = 2; k < poly.vertCount; ++k) {
      const SampleTriangle t{vertex(0), vertex(k - 1), vertex(k), base | static_cast<dtPolyRef>(i)};
      sum += triangleArea(t.a, t.b, t.c);
      triangles.push_back(t);
      cumulative_area.push_back(sum);
    }
    island_begin[poly_island[i] + 1] = static_cast<int32_t>(triangles.size());
  }
  for (int32_t r = 1; r <= islands; ++r)
    island_begin[r] = std::max(island_begin[r], island_begin[r - 1]);
}

NavMesh::NavMesh(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
NavMesh::~NavMesh() = default;
NavMesh::NavMesh(NavMesh&&) noexcept = default;
NavMesh& NavMesh::operator=(NavMesh&&) noexcept = default;

NavMesh NavMesh::build(const Scene& scene, const NavMeshParams& params) {
  const auto start = std::chrono::steady_clock::now();
  checkParams(params);
  const SceneMesh& mesh = scene.mesh;
  const std::string& where = scene.name.empty() ? std::string("scene") : scene.name;
  if (mesh.triangle_instance.size() != mesh.triangles.size())
    throw Error(where, "mesh has " + std::to_string(mesh.triangles.size()) + " triangles but " +
                           std::to_string(mesh.triangle_instance.size()) + " instance ids");

  // Input: every triangle but the ceilings', with Recast area ids chosen here rather than by
  // rcMarkWalkableTriangles so that only floors can be walkable.
  const float cos_slope = std::cos(degToRad(params.max_slope_deg));
  std::vector<int> tris;
  std::vector<unsigned char> areas;
  tris.reserve(mesh.triangles.size() * 3);
  areas.reserve(mesh.triangles.size());
  Aabb bounds;
  // Lowest walkable vertex, of an upward-facing triangle when there is one (a floor slab's
  // underside is walkable by winding but never stood on).
  float walkable_lo = std::numeric_limits<float>::max();
  float walkable_up_lo = std::numeric_limits<float>::max();
  bool any_walkable = false;
  // A scan without annotations labels no floor: then any flat enough upward face is floor.
  const bool floor_only =
      params.floor_only && std::any_of(scene.instances.begin(), scene.instances.end(),
                                       [](const Instance& i) { return i.category == "floor"; });
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    const int32_t id = mesh.triangle_instance[t];
    const Instance* instance = id >= 1 && static_cast<size_t>(id) <= scene.instances.size()
                                   ? &scene.instances[id - 1]
                                   : nullptr;
    if (instance != nullptr && instance->category == "ceiling") continue;
    const auto& tri = mesh.triangles[t];
    for (const uint32_t v : tri) {
      if (v >= mesh.positions.size())
        throw Error(where, "triangle " + std::to_string(t) + " uses vertex " + std::to_string(v) +
                               " of " + std::to_string(mesh.positions.size()));
    }
    const Vec3f a = mesh.positions[tri[0]], b = mesh.positions[tri[1]], c = mesh.positions[tri[2]];
    if (!std::isfinite(a.x + a.y + a.z + b.x + b.y + b.z + c.x + c.y + c.z))
      throw Error(where, "triangle " + std::to_string(t) + " has a non-finite vertex");
    const Vec3f n = normalize(cross(b - a, c - a));
    bool walkable;
    if (floor_only) {
      // Either winding: a floor's underside has no head room anyway, so it never counts.
      walkable = instance != nullptr && instance->category == "floor" && std::abs(n.y) >= cos_slope;
    } else {
      walkable = n.y >= cos_slope;
    }
    any_walkable = any_walkable || walkable;
    if (walkable) walkable_lo = std::min({walkable_lo, a.y, b.y, c.y});
    if (walkable && n.y > 0) walkable_up_lo = std::min({walkable_up_lo, a.y, b.y, c.y});
    for (const uint32_t v : tri) tris.push_back(static_cast<int>(v));
    areas.push_back(walkable ? RC_WALKABLE_AREA : RC_NULL_AREA);
    bounds.extend(a);
    bounds.extend(b);
    bounds.extend(c);
  }
  if (!any_walkable) throw Error(where, "navmesh: no walkable floor triangles");
  if (walkable_up_lo <= bounds.hi.y) walkable_lo = walkable_up_lo;

  rcConfig cfg{};
  cfg.cs = params.cell_size;
  cfg.ch = params.cell_height;
  cfg.walkableSlopeAngle = params.max_slope_deg;
  cfg.walkableHeight = std::max(3, cellsUp(params.agent_height, cfg.ch));
  cfg.walkableClimb = cellsDown(params.max_climb, cfg.ch);
  cfg.walkableRadius = cellsUp(params.agent_radius, cfg.cs);
  cfg.maxEdgeLen = static_cast<int>(params.max_edge_length / cfg.cs);
  cfg.maxSimplificationError = params.max_edge_error;
  cfg.minRegionArea = static_cast<int>(params.min_island_area / (cfg.cs * cfg.cs));
  cfg.mergeRegionArea = static_cast<int>(params.merge_region_area / (cfg.cs * cfg.cs));
  cfg.maxVertsPerPoly = DT_VERTS_PER_POLYGON;
  cfg.detailSampleDist =
      params.detail_sample_distance < 0.9f ? 0 : cfg.cs * params.detail_sample_distance;
  cfg.detailSampleMaxError = cfg.ch * params.detail_sample_max_error;
  // The walkable surface of a span is its top, rounded up to a whole cell above bmin. Putting
  // the lowest floor just below a cell boundary keeps the ground floor's navmesh within a
  // millimetre of the floor instead of up to a cell above it.
  const float below = std::ceil((walkable_lo - bounds.lo.y) / cfg.ch);
  cfg.bmin[0] = bounds.lo.x;
  cfg.bmin[1] = walkable_lo - (below + 0.98f) * cfg.ch;
  cfg.bmin[2] = bounds.lo.z;
  cfg.bmax[0] = bounds.hi.x;
  cfg.bmax[1] = bounds.hi.y + cfg.ch;
  cfg.bmax[2] = bounds.hi.z;
  rcCalcGridSize(cfg.bmin, cfg.bmax, cfg.cs, &cfg.width, &cfg.height);
  if (cfg.width <= 0 || cfg.height <= 0) throw Error(where, "navmesh: the floor has no extent");
  if (static_cast<double>(cfg.width) * cfg.height > 1e8)
    throw Error(where, "navmesh: scene too large for cell size " + std::to_string(cfg.cs));

  BuildContext ctx(where);
  const auto nverts = static_cast<int>(mesh.positions.size());
  const auto ntris = static_cast<int>(areas.size());
  const float* verts = data(mesh.positions[0]);

  std::unique_ptr<rcHeightfield, HeightfieldFree> solid(rcAllocHeightfield());
  ctx.check(solid != nullptr, "rcAllocHeightfield");
  ctx.check(
      rcCreateHeightfield(&ctx, *solid, cfg.width, cfg.height, cfg.bmin, cfg.bmax, cfg.cs, cfg.ch),
      "rcCreateHeightfield");
  ctx.check(rcRasterizeTriangles(&ctx, verts, nverts, tris.data(), areas.data(), ntris, *solid,
                                 cfg.walkableClimb),
            "rcRasterizeTriangles");
  // Low steps (a rug, a threshold) become walkable; spans without head room do not. No ledge
  // filter: a span at a drop has no connected neighbour there, so the erosion below already
  // keeps the agent's centre one radius from the edge; the filter would take one cell more.
  rcFilterLowHangingWalkableObstacles(&ctx, cfg.walkableClimb, *solid);
  rcFilterWalkableLowHeightSpans(&ctx, cfg.walkableHeight, *solid);

  std::unique_ptr<rcCompactHeightfield, CompactHeightfieldFree> chf(rcAllocCompactHeightfield());
  ctx.check(chf != nullptr, "rcAllocCompactHeightfield");
  ctx.check(rcBuildCompactHeightfield(&ctx, cfg.walkableHeight, cfg.walkableClimb, *solid, *chf),
            "rcBuildCompactHeightfield");
  solid.reset();
  ctx.check(rcErodeWalkableArea(&ctx, cfg.walkableRadius, *chf), "rcErodeWalkableArea");
  // Watershed regions: the best polygons for open rooms, and small isolated ones are dropped.
  ctx.check(rcBuildDistanceField(&ctx, *chf), "rcBuildDistanceField");
  ctx.check(rcBuildRegions(&ctx, *chf, 0, cfg.minRegionArea, cfg.mergeRegionArea),
            "rcBuildRegions");

  std::unique_ptr<rcContourSet, ContourSetFree> contours(rcAllocContourSet());
  ctx.check(contours != nullptr, "rcAllocContourSet");
  ctx.check(rcBuildContours(&ctx, *chf, cfg.maxSimplificationError, cfg.maxEdgeLen, *contours,
                            RC_CONTOUR_TESS_WALL_EDGES),
            "rcBuildContours");
  std::unique_ptr<rcPolyMesh, PolyMeshFree> pmesh(rcAllocPolyMesh());
  ctx.check(pmesh != nullptr, "rcAllocPolyMesh");
  ctx.check(rcBuildPolyMesh(&ctx, *contours, cfg.maxVertsPerPoly, *pmesh), "rcBuildPolyMesh");
  std::unique_ptr<rcPolyMeshDetail, PolyMeshDetailFree> dmesh(rcAllocPolyMeshDetail());
  ctx.check(dmesh != nullptr, "rcAllocPolyMeshDetail");
  ctx.check(rcBuildPolyMeshDetail(&ctx, *pmesh, *chf, cfg.detailSampleDist,
                                  cfg.detailSampleMaxError, *dmesh),
            "rcBuildPolyMeshDetail");
  chf.reset();
  contours.reset();

  if (pmesh->npolys == 0)
    throw Error(where, "navmesh: no navigable surface (floors too small or fully blocked)");
  // A single Detour tile indexes its vertices with 16 bits.
  if (pmesh->nverts >= 0xffff)
    throw Error(where, "navmesh: " + std::to_string(pmesh->nverts) +
                           " vertices, more than one tile holds; use a larger cell_size");
  for (int i = 0; i < pmesh->npolys; ++i)
    pmesh->flags[i] = pmesh->areas[i] == RC_NULL_AREA ? 0 : kWalkableFlag;

  dtNavMeshCreateParams create{};
  create.verts = pmesh->verts;
  create.vertCount = pmesh->nverts;
  create.polys = pmesh->polys;
  create.polyAreas = pmesh->areas;
  create.polyFlags = pmesh->flags;
  create.polyCount = pmesh->npolys;
  create.nvp = pmesh->nvp;
  create.detailMeshes = dmesh->meshes;
  create.detailVerts = dmesh->verts;
  create.detailVertsCount = dmesh->nverts;
  create.detailTris = dmesh->tris;
  create.detailTriCount = dmesh->ntris;
  create.walkableHeight = params.agent_height;
  create.walkableRadius = params.agent_radius;
  create.walkableClimb = params.max_climb;
  rcVcopy(create.bmin, pmesh->bmin);
  rcVcopy(create.bmax, pmesh->bmax);
  create.cs = cfg.cs;
  create.ch = cfg.ch;
  create.buildBvTree = true;
  unsigned char* nav_data = nullptr;
  int nav_size = 0;
  ctx.check(dtCreateNavMeshData(&create, &nav_data, &nav_size), "dtCreateNavMeshData");

  auto impl = std::make_unique<Impl>();
  impl->params = params;
  impl->erosion = static_cast<float>(cfg.walkableRadius) * cfg.cs;
  impl->nav.reset(dtAllocNavMesh());
  if (impl->nav == nullptr) {
    dtFree(nav_data);
    ctx.check(false, "dtAllocNavMesh");
  }
  if (dtStatusFailed(impl->nav->init(nav_data, nav_size, DT_TILE_FREE_DATA))) {
    dtFree(nav_data);
    ctx.check(false, "dtNavMesh::init");
  }
  impl->buildIslands();
  impl->seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  if (logLevel() >= LogLevel::kInfo) {
    char line[160];
    std::snprintf(line, sizeof(line),
                  ": navmesh: %d polygons, %zu islands, %.1f m2 navigable, built in %.0f ms",
                  impl->polygon_count, impl->island_area.size(), impl->total_area,
                  impl->seconds * 1e3);
    logInfo(where + line);
  }
  return NavMesh(std::move(impl));
}

const NavMeshParams& NavMesh::params() const { return impl_->params; }
float NavMesh::erosionRadius() const { return impl_->erosion; }
double NavMesh::buildSeconds() const { return impl_->seconds; }
int32_t NavMesh::polygonCount() const { return impl_->polygon_count; }
int32_t NavMesh::islandCount() const { return static_cast<int32_t>(impl_->island_area.size()); }
int32_t NavMesh::islandOfPolygon(int32_t polygon) const {
  COW_ASSERT(polygon >= 0 && polygon < impl_->polygon_count);
  return impl_->poly_island[polygon];
}
float NavMesh::islandArea(int32_t island) const {
  COW_ASSERT(island >= 0 && island < islandCount());
  return impl_->island_area[island];
}
int32_t NavMesh::largestIsland() const { return islandCount() > 0 ? 0 : -1; }
float NavMesh::navigableArea() const { return impl_->total_area; }
const dtNavMesh* NavMesh::detour() const { return impl_->nav.get(); }

std::vector<std::vector<Vec2f>> NavMesh::polygonOutlines() const {
  std::vector<std::vector<Vec2f>> outlines;
  const dtNavMesh* mesh = impl_->nav.get();
  const dtMeshTile* tile = mesh->getTile(0);
  if (tile == nullptr || tile->header == nullptr) return outlines;
  outlines.reserve(static_cast<size_t>(impl_->polygon_count));
  for (int32_t i = 0; i < impl_->polygon_count; ++i) {
    const dtPoly& poly = tile->polys[i];
    std::vector<Vec2f>& outline = outlines.emplace_back();
    for (int v = 0; v < poly.vertCount; ++v) {
      const float* p = &tile->verts[poly.verts[v] * 3];
      outline.push_back({p[0], p[2]});
    }
  }
  return outlines;
}

void NavQuery::QueryDeleter::operator()(dtNavMeshQuery* query) const { dtFreeNavMeshQuery(query); }

NavQuery::NavQuery(const NavMesh& mesh)
    : mesh_(mesh.impl_.get()), query_(dtAllocNavMeshQuery()), filter_(new dtQueryFilter) {
  COW_ASSERT(mesh_ != nullptr && query_ != nullptr);
  // One search node per polygon lets findPath explore the whole mesh; Detour indexes nodes
  // with 16 bits.
  const int nodes = std::clamp(mesh_->polygon_count + 8, 64, 65534);
  COW_ASSERT(dtStatusSucceed(query_->init(mesh_->nav.get(), nodes)));
  filter_->setIncludeFlags(kWalkableFlag);
  filter_->setExcludeFlags(0);
  path_polys_.resize(static_cast<size_t>(mesh_->polygon_count) + 1);
  straight_path_.resize(3 * (static_cast<size_t>(mesh_->polygon_count) + 2));
}
NavQuery::~NavQuery() = default;
NavQuery::NavQuery(NavQuery&&) noexcept = default;
NavQuery& NavQuery::operator=(NavQuery&&) noexcept = default;

std::optional<Vec3f> NavQuery::snap(Vec3f point, Vec3f half_extents) {
  dtPolyRef ref = 0;
  Vec3f nearest = point;
  query_->findNearestPoly(data(point), data(half_extents), filter_.get(), &ref, data(nearest));
  if (ref == 0) return std::nullopt;
  return nearest;
}

int32_t NavQuery::polygonAt(Vec3f point, float max_y_delta) {
  const Vec3f extents{kOverPolyExtent, std::max(max_y_delta, 0.0f), kOverPolyExtent};
  dtPolyRef ref = 0;
  Vec3f nearest = point;
  bool over = false;
  query_->findNearestPoly(data(point), data(extents), filter_.get(), &ref, data(nearest), &over);
  if (ref == 0 || !over || std::abs(nearest.y - point.y) > max_y_delta) return -1;
  return mesh_->polyIndex(ref);
}

int32_t NavQuery::islandOf(Vec3f point, Vec3f half_extents) {
  dtPolyRef ref = 0;
  Vec3f nearest = point;
  query_->findNearestPoly(data(point), data(half_extents), filter_.get(), &ref, data(nearest));
  if (ref == 0) return -1;
  return mesh_->poly_island[mesh_->polyIndex(ref)];
}

float NavQuery::geodesicDistance(Vec3f a, Vec3f b, std::vector<Vec3f>* path) {
  if (path != nullptr) path->clear();
  dtPolyRef start_ref = 0, end_ref = 0;
  Vec3f start = a, end = b;
  query_->findNearestPoly(data(a), data(kSnapExtents), filter_.get(), &start_ref, data(start));
  query_->findNearestPoly(data(b), data(kSnapExtents), filter_.get(), &end_ref, data(end));
  if (start_ref == 0 || end_ref == 0) return kUnreachable;
  // Different islands: no need to let A* exhaust the start's island to find out.
  if (mesh_->poly_island[mesh_->polyIndex(start_ref)] !=
      mesh_->poly_island[mesh_->polyIndex(end_ref)])
    return kUnreachable;

  int count = 0;
  const dtStatus found =
      query_->findPath(start_ref, end_ref, data(start), data(end), filter_.get(),
                       path_polys_.data(), &count, static_cast<int>(path_polys_.size()));
  if (dtStatusFailed(found) || count == 0 || path_polys_[count - 1] != end_ref) return kUnreachable;
  int corners = 0;
  const dtStatus straight = query_->findStraightPath(
      data(start), data(end), path_polys_.data(), count, straight_path_.data(), nullptr, nullptr,
      &corners, static_cast<int>(straight_path_.size() / 3));
  if (dtStatusFailed(straight) || corners == 0) return kUnreachable;

  float distance = 0;
  for (int i = 0; i < corners; ++i) {
    const Vec3f p{straight_path_[3 * i], straight_path_[3 * i + 1], straight_path_[3 * i + 2]};
    if (i > 0) {
      const Vec3f q{straight_path_[3 * i - 3], straight_path_[3 * i - 2],
                    straight_path_[3 * i - 1]};
      distance += length(p - q);
    }
    if (path != nullptr) path->push_back(p);
  }
  return distance;
}

float NavQuery::geodesicDistanceToAny(Vec3f a, std::span<const Vec3f> goals) {
  const std::optional<Vec3f> start = snap(a);
  if (!start) return kUnreachable;
  float best = kUnreachable;
  for (const Vec3f& goal : goals) {
    const std::optional<Vec3f> end = snap(goal);
    // The straight line between the snapped ends bounds the walk from below.
    if (!end || length(*end - *start) >= best) continue;
    best = std::min(best, geodesicDistance(*start, *end));
  }
  return best;
}

std::optional<Vec3f> NavQuery::pointFromUniforms(float u0, float u1, float u2, int32_t island) {
  const auto islands = static_cast<int32_t>(mesh_->island_area.size());
  COW_ASSERT(island == kAnyIsland || (island >= 0 && island < islands));
  const int32_t begin = island == kAnyIsland ? 0 : mesh_->island_begin[island];
  const int32_t end = island == kAnyIsland ? static_cast<int32_t>(mesh_->triangles.size())
                                           : mesh_->island_begin[island + 1];
  if (begin >= end) return std::nullopt;
  const std::vector<double>& cumulative = mesh_->cumulative_area;
  const double lo = begin > 0 ? cumulative[begin - 1] : 0.0;
  const double target =
      lo + std::clamp(static_cast<double>(u0), 0.0, 1.0) * (cumulative[end - 1] - lo);
  const auto it = std::upper_bound(cumulative.begin() + begin, cumulative.begin() + end, target);
  const int32_t index = std::min(static_cast<int32_t>(it - cumulative.begin()), end - 1);
  const SampleTriangle& t = mesh_->triangles[index];

  // Uniform in a triangle: sqrt of the first draw spreads points evenly from the apex a. The
  // clamps keep the point off the polygon's edges, where "over the polygon" is ambiguous.
  constexpr float kEdge = 1e-3f;
  const float s = std::clamp(std::sqrt(std::clamp(u1, 0.0f, 1.0f)), kEdge, 1 - kEdge);
  const float v = std::clamp(u2, kEdge, 1 - kEdge);
  Vec3f p = t.a * (1 - s) + t.b * (s * (1 - v)) + t.c * (s * v);
  float height = p.y;
  if (dtStatusSucceed(query_->getPolyHeight(t.ref, data(p), &height))) p.y = height;
  return p;
}

NavQuery::Move NavQuery::moveAlongSurface(Vec3f from, Vec3f to) {
  dtPolyRef ref = 0;
  Vec3f start = from;
  query_->findNearestPoly(data(from), data(kSnapExtents), filter_.get(), &ref, data(start));
  if (ref == 0) return {from, true};
  dtPolyRef visited[kMaxVisited];
  int visited_count = 0;
  Vec3f result = start;
  if (dtStatusFailed(query_->moveAlongSurface(ref, data(start), data(to), filter_.get(),
                                              data(result), visited, &visited_count, kMaxVisited)))
    return {from, true};
  // moveAlongSurface works in X/Z; the height comes from the polygon it ended on.
  float height = result.y;
  if (visited_count > 0 &&
      dtStatusSucceed(query_->getPolyHeight(visited[visited_count - 1], data(result), &height)))
    result.y = height;
  const float dx = result.x - to.x, dz = result.z - to.z;
  return {result, std::sqrt(dx * dx + dz * dz) > kCollisionTolerance};
}

bool RoomsReachability::allReachable() const {
  return std::all_of(rooms.begin(), rooms.end(),
                     [](const RoomReachability& r) { return r.reachable; });
}

RoomsReachability roomsReachable(const Scene& scene, const NavMesh& mesh, float sample_step) {
  COW_ASSERT(sample_step > 0);
  NavQuery query(mesh);
  const int32_t islands = mesh.islandCount();
  // samples[room * islands + island]: navigable samples of the room on that island.
  std::vector<int32_t> samples(scene.rooms.size() * static_cast<size_t>(islands), 0);
  // Rooms lie on the ground floor; a quarter metre leaves out beds and table tops.
  constexpr float kFloorTolerance = 0.25f;
  for (size_t r = 0; r < scene.rooms.size(); ++r) {
    const std::vector<Vec2f>& polygon = scene.rooms[r].polygon;
    if (polygon.size() < 3) continue;
    Vec2f lo = polygon[0], hi = polygon[0];
    for (const Vec2f p : polygon) {
      lo = {std::min(lo.x, p.x), std::min(lo.y, p.y)};
      hi = {std::max(hi.x, p.x), std::max(hi.y, p.y)};
    }
    const int nx = static_cast<int>(std::ceil((hi.x - lo.x) / sample_step));
    const int nz = static_cast<int>(std::ceil((hi.y - lo.y) / sample_step));
    for (int iz = 0; iz < nz; ++iz) {
      for (int ix = 0; ix < nx; ++ix) {
        const Vec2f p{lo.x + (ix + 0.5f) * sample_step, lo.y + (iz + 0.5f) * sample_step};
        if (!pointInPolygon(polygon, p)) continue;
        const int32_t polygon_index = query.polygonAt({p.x, 0.0f, p.y}, kFloorTolerance);
        if (polygon_index < 0) continue;
        ++samples[r * islands + mesh.islandOfPolygon(polygon_index)];
      }
    }
  }

  RoomsReachability result;
  std::vector<int32_t> rooms_on(static_cast<size_t>(islands), 0);
  for (size_t r = 0; r < scene.rooms.size(); ++r)
    for (int32_t i = 0; i < islands; ++i) rooms_on[i] += samples[r * islands + i] > 0 ? 1 : 0;
  // Islands are numbered by decreasing area, so the first maximum is the larger on ties.
  int32_t best = 0;
  for (int32_t i = 0; i < islands; ++i) {
    if (rooms_on[i] > best) {
      best = rooms_on[i];
      result.common_island = i;
    }
  }
  for (size_t r = 0; r < scene.rooms.size(); ++r) {
    RoomReachability room;
    room.room = static_cast<int32_t>(r);
    int32_t total = 0, most = 0;
    for (int32_t i = 0; i < islands; ++i) {
      const int32_t n = samples[r * islands + i];
      total += n;
      if (n > most) {
        most = n;
        room.island = i;
      }
    }
    room.navigable_area = static_cast<float>(total) * sample_step * sample_step;
    room.reachable = result.common_island >= 0 && samples[r * islands + result.common_island] > 0;
    result.rooms.push_back(room);
  }
  return result;
}

}  // namespace cow
