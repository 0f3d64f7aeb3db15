// The ObjectNav episode sampler (scenes/episodes.hpp).
#include "scenes/episodes.hpp"

#include <algorithm>
#include <cmath>
#include <optional>
#include <utility>

#include "engine/error.hpp"
#include "engine/rng.hpp"

namespace cow {
namespace {

// Height difference within which a stored point counts as on the navmesh, metres.
constexpr float kOnMeshTolerance = 0.05f;

// Horizontal (x, z) distance from p to the box's footprint, 0 inside it.
float footprintDistance(const Aabb& box, float x, float z) {
  const float dx = std::max({box.lo.x - x, 0.0f, x - box.hi.x});
  const float dz = std::max({box.lo.z - z, 0.0f, z - box.hi.z});
  return std::sqrt(dx * dx + dz * dz);
}

// Navigable points on a world-aligned grid within view_radius of the instance's footprint from
// whose eye height the instance is visible, in grid order (x, then z). The grid is offset by a
// quarter step, so that with the default 0.1 m step and 0.05 m navmesh cells its points are
// cell centres, never on the cell boundaries where polygon edges run.
std::vector<Vec3f> viewPoints(const Instance& instance, NavQuery& query,
                              const VisibilityFn& visible, const EpisodeSamplerParams& params) {
  std::vector<Vec3f> points;
  const Aabb& box = instance.bounds;
  const float step = params.view_grid_step, r = params.view_radius;
  auto coordinate = [step](int64_t i) { return (static_cast<float>(i) + 0.25f) * step; };
  const auto lo_x = static_cast<int64_t>(std::floor((box.lo.x - r) / step)) - 1;
  const auto hi_x = static_cast<int64_t>(std::ceil((box.hi.x + r) / step));
  const auto lo_z = static_cast<int64_t>(std::floor((box.lo.z - r) / step)) - 1;
  const auto hi_z = static_cast<int64_t>(std::ceil((box.hi.z + r) / step));
  // Only the floor (y = 0, the Scene contract) is walkable; snapping in a thin column keeps
  // the candidate's x and z and takes the navmesh's height there.
  const Vec3f column{0.25f * step, 0.5f, 0.25f * step};
  for (int64_t ix = lo_x; ix <= hi_x; ++ix) {
    for (int64_t iz = lo_z; iz <= hi_z; ++iz) {
      const float x = coordinate(ix), z = coordinate(iz);
      if (footprintDistance(box, x, z) > r) continue;
      const Vec3f candidate{x, 0.0f, z};
      if (!query.isNavigable(candidate)) continue;
      const std::optional<Vec3f> on_mesh = query.snap(candidate, column);
      // A point on a polygon's edge may snap to the neighbour it is not over: keep only points
      // that are navigable as stored.
      if (!on_mesh || !query.isNavigable(*on_mesh, kOnMeshTolerance)) continue;
      const Vec3f eye = *on_mesh + Vec3f{0.0f, params.camera_height, 0.0f};
      if (visible(eye, instance)) points.push_back(*on_mesh);
    }
  }
  return points;
}

// The goals of one category in the house and where an episode for it may start.
struct CategoryGoals {
  std::string name;
  std::vector<ObjectGoal> goals;
  std::vector<Vec3f> view_points;  // of every goal, for geodesicDistanceToAny
  std::vector<int32_t> islands;    // ascending, those holding a view point
  std::vector<double> island_cdf;  // cumulative island area, [Size: islands]
};

}  // namespace

VisibilityFn visibilityByRays(FirstHitFn first_hit, float max_elevation_deg) {
  const float max_slope = std::tan(degToRad(std::clamp(max_elevation_deg, 0.0f, 89.9f)));
  return [first_hit = std::move(first_hit), max_slope](Vec3f eye, const Instance& instance) {
    if (instance.bounds.empty()) return false;
    const Vec3f c = instance.bounds.centre();
    const Vec3f q = instance.bounds.size() * 0.25f;  // halfway from the centre to a face
    const float reach = length(instance.bounds.size());
    const Vec3f targets[7] = {c,
                              c + Vec3f{q.x, 0, 0},
                              c - Vec3f{q.x, 0, 0},
                              c + Vec3f{0, q.y, 0},
                              c - Vec3f{0, q.y, 0},
                              c + Vec3f{0, 0, q.z},
                              c - Vec3f{0, 0, q.z}};
    for (const Vec3f& target : targets) {
      const Vec3f d = target - eye;
      const float distance = length(d);
      if (distance < 1e-4f) continue;
      const float horizontal = std::sqrt(d.x * d.x + d.z * d.z);
      if (std::abs(d.y) > max_slope * horizontal) continue;
      // The ray may pass through the box's empty middle (a chair's) and still meet the far side.
      if (first_hit(eye, d * (1.0f / distance), distance + reach) == instance.id) return true;
    }
    return false;
  };
}

SampledEpisodes sampleEpisodes(const Scene& scene, const NavMesh& navmesh,
                               std::string_view scene_id,
                               std::span<const std::string_view> categories,
                               const VisibilityFn& visible, int32_t count, uint64_t seed,
                               const EpisodeSamplerParams& params) {
  COW_ASSERT(count >= 0);
  COW_ASSERT(params.view_grid_step > 0 && params.view_radius >= 0 && params.max_attempts > 0);
  SampledEpisodes out;
  NavQuery query(navmesh);

  std::vector<CategoryGoals> present;
  for (const std::string_view category : categories) {
    CategoryGoals c;
    c.name = std::string(category);
    for (const Instance& instance : scene.instances) {
      if (instance.category != category || instance.bounds.empty()) continue;
      ObjectGoal goal;
      goal.object_id = instance.id;
      goal.object_category = c.name;
      goal.position = instance.bounds.centre();
      goal.view_points = viewPoints(instance, query, visible, params);
      if (goal.view_points.empty()) {
        ++out.rejected.goals_without_view;
        continue;
      }
      c.view_points.insert(c.view_points.end(), goal.view_points.begin(), goal.view_points.end());
      c.goals.push_back(std::move(goal));
    }
    if (c.goals.empty()) continue;
    for (const Vec3f& p : c.view_points) {
      const int32_t island = query.islandOf(p);
      if (island >= 0) c.islands.push_back(island);
    }
    std::sort(c.islands.begin(), c.islands.end());
    c.islands.erase(std::unique(c.islands.begin(), c.islands.end()), c.islands.end());
    double total = 0;
    for (const int32_t island : c.islands) {
      total += navmesh.islandArea(island);
      c.island_cdf.push_back(total);
    }
    if (c.islands.empty()) continue;
    out.goals_by_category[goalsKey(scene_id, c.name)] = c.goals;
    present.push_back(std::move(c));
  }
  if (present.empty()) return out;

  out.episodes.reserve(static_cast<size_t>(count));
  for (int32_t i = 0; i < count; ++i) {
    if (params.progress && i > 0 && i % 256 == 0) params.progress(i);
    const int64_t id = params.first_episode_id + i;
    Rng rng(seed, id, rng_streams::kEpisode);
    const CategoryGoals& c =
        present[static_cast<size_t>(rng.uniformInt(0, static_cast<int64_t>(present.size()) - 1))];
    bool accepted = false;
    for (int32_t attempt = 0; attempt < params.max_attempts && !accepted; ++attempt) {
      const double pick = rng.uniform() * c.island_cdf.back();
      const size_t k = std::min<size_t>(
          static_cast<size_t>(std::upper_bound(c.island_cdf.begin(), c.island_cdf.end(), pick) -
                              c.island_cdf.begin()),
          c.islands.size() - 1);
      const std::optional<Vec3f> start =
          query.randomPoint([&] { return rng.uniformFloat(); }, c.islands[k]);
      if (!start) {
        ++out.rejected.off_mesh;
        continue;
      }
      const float distance = query.geodesicDistanceToAny(*start, c.view_points);
      if (!std::isfinite(distance)) {
        ++out.rejected.unreachable;
      } else if (distance < params.min_geodesic) {
        ++out.rejected.too_close;
      } else if (distance > params.max_geodesic) {
        ++out.rejected.too_far;
      } else {
        ObjectNavEpisode e;
        e.episode_id = std::to_string(id);
        e.scene_id = std::string(scene_id);
        e.start_position = *start;
        e.start_yaw = rng.uniformFloat() * (2.0f * kPi);
        e.object_category = c.name;
        e.geodesic_distance = distance;
        out.episodes.push_back(std::move(e));
        accepted = true;
      }
    }
    if (!accepted) ++out.rejected.given_up;
  }
  return out;
}

}  // namespace cow
