// ObjectNav episodes: where an agent starts and which category it must find, the goals (object
// instances with the navigable points they can be seen from), datasets in habitat-lab's
// ObjectNav-v1 layout (json.gz), and the sampler that makes them for a generated house.
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <map>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "engine/math.hpp"
#include "scenes/navmesh.hpp"
#include "scenes/scene.hpp"

namespace cow {

struct ObjectNavEpisode {
  std::string episode_id;  // habitat-lab keeps ids as strings; ours are decimal integers
  std::string scene_id;    // house name, or a path like "mp3d/x/x.glb" in habitat-lab's files
  Vec3f start_position;    // on the navmesh, metres
  float start_yaw = 0;     // radians about +Y, 0 looks along -Z (components/pose.hpp)
  std::string object_category;
  float geodesic_distance = 0;  // metres from the start to the nearest view point of the category
};

// One instance of a goal category. Success in ObjectNav is stopping near a view point.
struct ObjectGoal {
  int32_t object_id = 0;           // Instance::id in the scene
  std::string object_category;     // same as the category of its goals_by_category key
  Vec3f position;                  // centre of the instance's bounding box
  std::vector<Vec3f> view_points;  // navigable points (on the navmesh) it is visible from
};

// The key of a category's goals in goals_by_category, as habitat-lab forms it:
// "<basename of scene_id>_<category>" ("x.glb_chair" for "mp3d/x/x.glb").
std::string goalsKey(std::string_view scene_id, std::string_view category);

struct ObjectNavDataset {
  std::vector<ObjectNavEpisode> episodes;  // in dataset order (ours: by house, then sampling)
  std::map<std::string, std::vector<ObjectGoal>> goals_by_category;  // goalsKey -> instances
  // category_to_task_category_id: a category's id is its index. Empty: the writer lists the
  // categories of the episodes and goals, sorted.
  std::vector<std::string> categories;
};

// Reads a dataset in habitat-lab's ObjectNav-v1 layout, gzip-compressed or plain JSON (the
// content is what tells). Keys the engine does not use are ignored. Every episode must find
// its goals under goalsKey(scene_id, object_category). Throws cow::Error(path, "field
// episodes[3].start_position: what is wrong") for malformed JSON, a missing or mistyped field.
ObjectNavDataset readObjectNavDataset(const std::filesystem::path& path);
ObjectNavDataset objectNavDatasetFromJson(const std::string& text, const std::string& where);

// Writes the dataset so that habitat-lab's ObjectNavDatasetV1 loads it: gzip-compressed when
// the path ends in ".gz", else plain JSON. Equal datasets give equal bytes: fixed key order,
// floats in their shortest round-trip form, view point rotations facing the goal's centre.
void writeObjectNavDataset(const std::filesystem::path& path, const ObjectNavDataset& dataset);
std::string objectNavDatasetToJson(const ObjectNavDataset& dataset);

// Whether `instance` can be seen by a camera at `eye` (world coordinates, metres).
using VisibilityFn = std::function<bool(Vec3f eye, const Instance& instance)>;
// The instance id of the first surface a ray meets within t_max metres, 0 for none; `direction`
// has unit length. systems/render's firstHitInstance answers it for a RenderScene.
using FirstHitFn = std::function<int32_t(Vec3f origin, Vec3f direction, float t_max)>;

// Visibility by rays: an instance is visible when a ray from the eye toward its box centre, or
// toward a point halfway from the centre to one of its six faces, first hits that instance.
// Targets more than max_elevation_deg above or below the horizon are out of a level camera's
// view (45 deg: half the vertical field of view of the default 90-degree square camera) and
// are not tried.
VisibilityFn visibilityByRays(FirstHitFn first_hit, float max_elevation_deg = 45.0f);

struct EpisodeSamplerParams {
  float camera_height = 0.88f;   // eye above the navmesh, metres (LoCoBot)
  float view_radius = 1.0f;      // view points lie within this horizontal distance of the box
  float view_grid_step = 0.1f;   // spacing of view point candidates, metres (world-aligned)
  float min_geodesic = 1.0f;     // starts nearer than this to every view point are rejected
  float max_geodesic = 30.0f;    // and those farther than this (habitat's ObjectNav range)
  int32_t max_attempts = 200;    // start draws per episode before it is given up
  int64_t first_episode_id = 0;  // episode i gets id first_episode_id + i
  // Called with the episodes drawn so far, every 256 of them (long runs show progress).
  std::function<void(int32_t drawn)> progress;
};

// Why start draws were thrown away, and how many episodes ran out of attempts.
struct EpisodeRejections {
  int64_t off_mesh = 0;            // the draw gave no navigable point
  int64_t unreachable = 0;         // no view point of the category on a walkable path
  int64_t too_close = 0;           // geodesic distance below min_geodesic
  int64_t too_far = 0;             // above max_geodesic
  int64_t given_up = 0;            // episodes dropped after max_attempts draws
  int64_t goals_without_view = 0;  // instances of a goal category seen from no view point
};

struct SampledEpisodes {
  std::vector<ObjectNavEpisode> episodes;                            // in id order
  std::map<std::string, std::vector<ObjectGoal>> goals_by_category;  // goalsKey -> instances
  EpisodeRejections rejected;
};

// `count` episodes in one house. Goals are the instances whose category is in `categories` and
// that are visible from at least one view point; each episode picks one such category
// uniformly, then a start uniformly by area on the navmesh islands that hold its view points,
// with a uniform yaw; its geodesic distance is geodesicDistanceToAny(start, all view points of
// the category). Draws of episode i come from Rng(seed, first_episode_id + i, kEpisode), so the
// same inputs give the same episodes. A house without any goal gives no episodes.
SampledEpisodes sampleEpisodes(const Scene& scene, const NavMesh& navmesh,
                               std::string_view scene_id,
                               std::span<const std::string_view> categories,
                               const VisibilityFn& visible, int32_t count, uint64_t seed,
                               const EpisodeSamplerParams& params = {});

}  // namespace cow
