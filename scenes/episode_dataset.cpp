// ObjectNav datasets on disk, in habitat-lab's ObjectNav-v1 layout (scenes/episodes.hpp).
#include <zlib.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdlib>
#include <map>
#include <numbers>
#include <set>
#include <string>

#include "engine/error.hpp"
#include "json/json.hpp"
#include "scenes/episodes.hpp"

namespace cow {
namespace {

Json vec3(Vec3f v) {
  return Json::array({shortestDouble(v.x), shortestDouble(v.y), shortestDouble(v.z)});
}

// habitat-sim's rotation of an agent with yaw `yaw` about +Y: quaternion (x, y, z, w). In
// doubles: yawOfQuaternion then gives the very float back (a float quaternion would lose a bit
// now and then, and a dataset written again would differ).
Json yawQuaternion(float yaw) {
  const double half = 0.5 * static_cast<double>(yaw);
  return Json::array({0.0, std::sin(half), 0.0, std::cos(half)});
}

// Yaw of the heading -Z turns to under `q` (x, y, z, w): exact for rotations about +Y, and the
// heading's direction seen from above for any other rotation.
float yawOfQuaternion(double x, double y, double z, double w) {
  // The rotated -Z axis is -(2(xz + wy), 2(yz - wx), 1 - 2(x^2 + y^2)).
  const double fx = -2.0 * (x * z + w * y);
  const double fz = -(1.0 - 2.0 * (x * x + y * y));
  // forward = (-sin yaw, 0, -cos yaw); the yaw is given in [0, 2 pi) as the sampler draws it.
  double yaw = std::atan2(-fx, -fz);
  if (yaw < 0) yaw += 2.0 * std::numbers::pi;  // not the float kPi: a written yaw reads back
  const float out = static_cast<float>(yaw);
  return out < 2.0f * kPi ? out : 0.0f;
}

// The yaw of a habitat-sim rotation quaternion (x, y, z, w), any norm but 0.
float yawField(const JsonFields& f, const std::string& key) {
  const auto q = f.numbers(key, 4);
  const double norm = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  if (norm < 1e-6) f.fail(key, "expected a unit quaternion (x, y, z, w)");
  return yawOfQuaternion(q[0] / norm, q[1] / norm, q[2] / norm, q[3] / norm);
}

// A point of a house: finite, and within 10 km of the origin (farther is no house, and would
// only lose precision in every float after it).
Vec3f positionField(const JsonFields& f, const std::string& key) {
  const Vec3f p = f.v3(key);
  constexpr float kFarthest = 1e4f;
  if (!(std::abs(p.x) <= kFarthest && std::abs(p.y) <= kFarthest && std::abs(p.z) <= kFarthest))
    f.fail(key, "coordinates beyond 10 km");
  return p;
}

ObjectNavEpisode episodeFromJson(const JsonFields& f) {
  ObjectNavEpisode e;
  e.episode_id = f.id("episode_id");
  e.scene_id = f.str("scene_id");
  e.start_position = positionField(f, "start_position");
  e.start_yaw = yawField(f, "start_rotation");
  e.object_category = f.str("object_category");
  e.geodesic_distance = f.object("info").flt("geodesic_distance");
  if (e.geodesic_distance < 0) f.object("info").fail("geodesic_distance", "must not be negative");
  return e;
}

ObjectGoal goalFromJson(const JsonFields& f) {
  ObjectGoal g;
  g.object_id = f.i32("object_id");
  g.object_category = f.str("object_category");
  g.position = positionField(f, "position");
  const Json& views = f.array("view_points");
  // Success and SPL are measured to the view points: a goal without one can never be reached.
  if (views.empty()) f.fail("view_points", "a goal needs at least one view point");
  for (size_t i = 0; i < views.size(); ++i) {
    const JsonFields view = f.element(views[i], indexed("view_points", i));
    // The rotation a view point was found with is not needed: the agent may face any way.
    g.view_points.push_back(positionField(view.object("agent_state"), "position"));
  }
  return g;
}

std::vector<std::string> datasetCategories(const ObjectNavDataset& dataset) {
  if (!dataset.categories.empty()) return dataset.categories;
  std::set<std::string> seen;
  for (const ObjectNavEpisode& e : dataset.episodes) seen.insert(e.object_category);
  for (const auto& [key, goals] : dataset.goals_by_category)
    for (const ObjectGoal& g : goals) seen.insert(g.object_category);
  return {seen.begin(), seen.end()};
}

std::string readAll(const std::filesystem::path& path) {
  // gzread passes a file that is not gzip through unchanged, so one reader serves both.
  gzFile file = gzopen(path.c_str(), "rb");
  if (file == nullptr) throw Error(path.string(), "cannot open the episode dataset");
  std::string text;
  char buffer[1 << 16];
  for (;;) {
    const int n = gzread(file, buffer, sizeof buffer);
    if (n < 0) {
      int code = 0;
      const std::string message = gzerror(file, &code);
      gzclose(file);
      throw Error(path.string(), "cannot read the episode dataset (" + message + ")");
    }
    if (n == 0) break;
    text.append(buffer, static_cast<size_t>(n));
  }
  gzclose(file);
  return text;
}

}  // namespace

std::string goalsKey(std::string_view scene_id, std::string_view category) {
  const size_t slash = scene_id.find_last_of('/');
  const std::string_view base =
      slash == std::string_view::npos ? scene_id : scene_id.substr(slash + 1);
  std::string key(base);
  key += '_';
  key += category;
  return key;
}

ObjectNavDataset objectNavDatasetFromJson(const std::string& text, const std::string& where) {
  const Json root = parseJson(text, where);
  const JsonFields top(root, "", where);
  ObjectNavDataset dataset;

  if (top.has("category_to_task_category_id")) {
    const JsonFields ids = top.object("category_to_task_category_id");
    std::map<int32_t, std::string> by_id;
    for (const auto& [name, value] : ids.json().items()) {
      const int32_t id = ids.i32(name);
      if (id < 0) ids.fail(name, "must not be negative");
      if (!by_id.emplace(id, name).second)
        ids.fail(name, "id " + std::to_string(id) + " is used twice");
    }
    int32_t expected = 0;
    for (const auto& [id, name] : by_id) {
      if (id != expected) ids.fail(name, "ids must run 0, 1, 2... without gaps");
      dataset.categories.push_back(name);
      ++expected;
    }
  }

  const Json& episodes = top.array("episodes");
  dataset.episodes.reserve(episodes.size());
  std::map<std::string, size_t> first_with_id;
  for (size_t i = 0; i < episodes.size(); ++i) {
    const JsonFields episode = top.element(episodes[i], indexed("episodes", i));
    dataset.episodes.push_back(episodeFromJson(episode));
    const auto [it, fresh] = first_with_id.emplace(dataset.episodes.back().episode_id, i);
    if (!fresh)
      episode.fail("episode_id",
                   "'" + it->first + "' is also the id of " + indexed("episodes", it->second));
  }

  // habitat-lab's files without any episode (a split's index file) need no goals.
  if (!episodes.empty() || top.has("goals_by_category")) {
    const JsonFields goals = top.object("goals_by_category");
    for (const auto& [key, list] : goals.json().items()) {
      if (!list.is_array()) goals.fail(key, "expected an array");
      std::vector<ObjectGoal>& out = dataset.goals_by_category[key];
      for (size_t i = 0; i < list.size(); ++i)
        out.push_back(goalFromJson(goals.element(list[i], indexed(key, i))));
    }
  }

  for (size_t i = 0; i < dataset.episodes.size(); ++i) {
    const ObjectNavEpisode& e = dataset.episodes[i];
    const std::string key = goalsKey(e.scene_id, e.object_category);
    const auto it = dataset.goals_by_category.find(key);
    if (it == dataset.goals_by_category.end() || it->second.empty())
      throw Error(where, "field " + indexed("episodes", i) +
                             ": no goals under goals_by_category[\"" + key + "\"]");
  }
  return dataset;
}

std::string objectNavDatasetToJson(const ObjectNavDataset& dataset) {
  Json root = Json::object();
  Json episodes = Json::array();
  for (const ObjectNavEpisode& e : dataset.episodes) {
    Json j = Json::object();
    j["episode_id"] = e.episode_id;
    j["scene_id"] = e.scene_id;
    j["start_position"] = vec3(e.start_position);
    j["start_rotation"] = yawQuaternion(e.start_yaw);
    j["info"] = Json{{"geodesic_distance", shortestDouble(e.geodesic_distance)}};
    // habitat-lab fills an episode's goals from goals_by_category; the list must be there.
    j["goals"] = Json::array();
    j["start_room"] = nullptr;
    j["shortest_paths"] = nullptr;
    j["object_category"] = e.object_category;
    episodes.push_back(std::move(j));
  }
  root["episodes"] = std::move(episodes);

  Json goals = Json::object();
  for (const auto& [key, list] : dataset.goals_by_category) {
    Json out = Json::array();
    for (const ObjectGoal& g : list) {
      Json views = Json::array();
      for (const Vec3f& p : g.view_points) {
        // Facing the goal's centre: forward (-sin yaw, -cos yaw) points at it.
        const float yaw = std::atan2(-(g.position.x - p.x), -(g.position.z - p.z));
        views.push_back(
            Json{{"agent_state", Json{{"position", vec3(p)}, {"rotation", yawQuaternion(yaw)}}},
                 {"iou", nullptr}});
      }
      Json j = Json::object();
      j["object_id"] = g.object_id;
      j["object_name"] = g.object_category + "_" + std::to_string(g.object_id);
      j["object_category"] = g.object_category;
      j["position"] = vec3(g.position);
      j["radius"] = nullptr;
      j["room_id"] = nullptr;
      j["room_name"] = nullptr;
      j["view_points"] = std::move(views);
      out.push_back(std::move(j));
    }
    goals[key] = std::move(out);
  }
  root["goals_by_category"] = std::move(goals);

  // habitat-lab requires both maps, with the same keys.
  Json ids = Json::object();
  const std::vector<std::string> categories = datasetCategories(dataset);
  for (size_t i = 0; i < categories.size(); ++i) ids[categories[i]] = static_cast<int32_t>(i);
  root["category_to_task_category_id"] = ids;
  root["category_to_scene_annotation_category_id"] = ids;

  return prettyJson(root, 96, 2) + "\n";
}

ObjectNavDataset readObjectNavDataset(const std::filesystem::path& path) {
  return objectNavDatasetFromJson(readAll(path), path.string());
}

void writeObjectNavDataset(const std::filesystem::path& path, const ObjectNavDataset& dataset) {
  const std::string text = objectNavDatasetToJson(dataset);
  const std::string where = path.string();
  const bool gzip = where.size() >= 3 && where.compare(where.size() - 3, 3, ".gz") == 0;
  // zlib's own gzip header carries no time stamp or name, so equal text gives equal bytes.
  gzFile file = gzopen(path.c_str(), gzip ? "wb9" : "wbT");
  if (file == nullptr) throw Error(where, "cannot write the episode dataset");
  size_t done = 0;
  while (done < text.size()) {
    const unsigned chunk = static_cast<unsigned>(std::min<size_t>(text.size() - done, 1u << 30));
    if (gzwrite(file, text.data() + done, chunk) != static_cast<int>(chunk)) {
      gzclose(file);
      throw Error(where, "write failed");
    }
    done += chunk;
  }
  if (gzclose(file) != Z_OK) throw Error(where, "write failed");
}

}  // namespace cow
