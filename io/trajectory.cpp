#include "io/trajectory.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <system_error>
#include <utility>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "components/episode.hpp"
#include "components/map.hpp"
#include "components/odometry.hpp"
#include "components/pose.hpp"
#include "engine/error.hpp"
#include "engine/shared_files.hpp"
#include "json/json.hpp"
#include "systems/mapping.hpp"

namespace cow {
namespace fs = std::filesystem;

namespace {

double tenthOfMillimetre(float v) { return std::round(static_cast<double>(v) * 1e4) / 1e4; }

Json pathJson(const std::vector<Vec2f>& path) {
  Json points = Json::array();
  for (const Vec2f& p : path) points.push_back({tenthOfMillimetre(p.x), tenthOfMillimetre(p.y)});
  return points;
}

std::vector<Vec2f> parsePath(const JsonFields& f, const std::string& key) {
  const Json& points = f.array(key);
  std::vector<Vec2f> path;
  path.reserve(points.size());
  for (size_t i = 0; i < points.size(); ++i) {
    const Json& p = points[i];
    if (!p.is_array() || p.size() != 2 || !p[0].is_number() || !p[1].is_number())
      f.fail(indexed(key, i), "expected [x, z]");
    const Vec2f v{p[0].get<float>(), p[1].get<float>()};
    if (!std::isfinite(v.x) || !std::isfinite(v.y)) f.fail(indexed(key, i), "must be finite");
    path.push_back(v);
  }
  return path;
}

// ---- The map picture ------------------------------------------------------------------------

const cv::Vec3b kUnknown{228, 228, 228};  // BGR
const cv::Vec3b kFree{255, 255, 255};
const cv::Vec3b kOccupied{60, 60, 60};
const cv::Scalar kTruePath{60, 160, 40};          // green
const cv::Scalar kDeadReckonedPath{40, 40, 215};  // red
const cv::Scalar kCorrectedPath{200, 110, 30};    // blue
constexpr int kMarginCells = 4;
constexpr int kLabelPx = 22;

// The cells of both maps that are known, with the paths, as a square window of the grid.
struct Window {
  int col0 = 0, row0 = 0, side = 1, px_per_cell = 1;
};

Window windowOf(const MapGrid& grid, Vec2f origin, std::span<const uint8_t> a,
                std::span<const uint8_t> b, const EpisodeTrajectory& t) {
  int lo_c = std::numeric_limits<int>::max(), lo_r = lo_c, hi_c = -1, hi_r = -1;
  const auto include = [&](int c, int r) {
    lo_c = std::min(lo_c, c), hi_c = std::max(hi_c, c);
    lo_r = std::min(lo_r, r), hi_r = std::max(hi_r, r);
  };
  for (int r = 0; r < grid.size; ++r)
    for (int c = 0; c < grid.size; ++c) {
      const auto i = static_cast<size_t>(grid.index(c, r));
      if (a[i] != 0 || b[i] != 0) include(c, r);
    }
  for (const auto* path : {&t.truth, &t.estimated, &t.dead_reckoned})
    for (const Vec2f& p : *path) {
      const MapIndex m = worldToMapIndex(grid, origin, p.x, p.y);
      include(std::clamp(m.col, 0, grid.size - 1), std::clamp(m.row, 0, grid.size - 1));
    }
  Window w;
  if (hi_c < 0) return w;
  w.side = std::min(grid.size, std::max(hi_c - lo_c, hi_r - lo_r) + 1 + 2 * kMarginCells);
  w.col0 = std::clamp((lo_c + hi_c + 1 - w.side) / 2, 0, grid.size - w.side);
  w.row0 = std::clamp((lo_r + hi_r + 1 - w.side) / 2, 0, grid.size - w.side);
  w.px_per_cell = std::clamp(420 / w.side, 2, 8);
  return w;
}

// One panel: the map's cells, the true path and the path the map was made along.
cv::Mat panel(const MapGrid& grid, Vec2f origin, std::span<const uint8_t> occupancy,
              const Window& w, const std::vector<Vec2f>& truth, const std::vector<Vec2f>& path,
              const cv::Scalar& colour, const std::string& label) {
  const int px = w.px_per_cell, side = w.side * px;
  cv::Mat image(side + kLabelPx, side, CV_8UC3, cv::Scalar(255, 255, 255));
  for (int r = 0; r < w.side; ++r)
    for (int c = 0; c < w.side; ++c) {
      const auto cell =
          static_cast<MapCell>(occupancy[static_cast<size_t>(grid.index(w.col0 + c, w.row0 + r))]);
      const cv::Vec3b v = cell == MapCell::kOccupied ? kOccupied
                          : cell == MapCell::kFree   ? kFree
                                                     : kUnknown;
      image(cv::Rect(c * px, kLabelPx + r * px, px, px)).setTo(cv::Scalar(v[0], v[1], v[2]));
    }
  const auto toPixel = [&](Vec2f p) {
    const float cells_x = (p.x - origin.x) / grid.cell_m - static_cast<float>(w.col0);
    const float cells_z = (p.y - origin.y) / grid.cell_m - static_cast<float>(w.row0);
    return cv::Point(static_cast<int>(std::lround(cells_x * static_cast<float>(px))),
                     kLabelPx + static_cast<int>(std::lround(cells_z * static_cast<float>(px))));
  };
  const auto polyline = [&](const std::vector<Vec2f>& points, const cv::Scalar& c, int width) {
    for (size_t i = 1; i < points.size(); ++i)
      cv::line(image, toPixel(points[i - 1]), toPixel(points[i]), c, width, cv::LINE_AA);
  };
  // The true path last and thin: visible where the other hides it.
  polyline(path, colour, 2);
  polyline(truth, kTruePath, 1);
  if (!truth.empty()) cv::circle(image, toPixel(truth.front()), 5, kTruePath, -1, cv::LINE_AA);
  cv::putText(image, label, {4, 16}, cv::FONT_HERSHEY_SIMPLEX, 0.45, colour, 1, cv::LINE_AA);
  return image;
}

// The keyframes fused at their dead-reckoned poses, beside the same at their corrected ones.
void writeSlamMaps(const NavigationWorld& world, int32_t slot, const EpisodeTrajectory& t,
                   const fs::path& path) {
  const MapGrid& grid = world.setup().mapping.grid;
  const Vec2f origin = world.table().get(kMapOrigin)[static_cast<size_t>(slot)];
  Table maps(2);
  addMapColumns(maps, grid);
  for (int32_t m = 0; m < 2; ++m) maps.get(kMapOrigin)[static_cast<size_t>(m)] = origin;
  world.slam()->fuseKeyframes(slot, SlamSystem::KeyframePoses::kDeadReckoned, maps, 0);
  world.slam()->fuseKeyframes(slot, SlamSystem::KeyframePoses::kCorrected, maps, 1);
  const std::span<const uint8_t> uncorrected = maps.slot(kMapOccupancy, 0);
  const std::span<const uint8_t> corrected = maps.slot(kMapOccupancy, 1);
  const Window w = windowOf(grid, origin, uncorrected, corrected, t);
  const cv::Mat left = panel(grid, origin, uncorrected, w, t.truth, t.dead_reckoned,
                             kDeadReckonedPath, "dead reckoning");
  const cv::Mat right =
      panel(grid, origin, corrected, w, t.truth, t.estimated, kCorrectedPath, "slam (corrected)");
  cv::Mat both;
  cv::hconcat(
      std::vector<cv::Mat>{left, cv::Mat(left.rows, 6, CV_8UC3, cv::Scalar::all(255)), right},
      both);
  std::vector<uchar> png;
  if (!cv::imencode(".png", both, png)) throw Error(path.string(), "cannot encode the image");
  writeFileAtomically(path,
                      std::string_view(reinterpret_cast<const char*>(png.data()), png.size()));
}

}  // namespace

fs::path trajectoryPath(const fs::path& dir, int64_t index) {
  return dir / ("episode_" + std::to_string(index) + ".json");
}

fs::path trajectoryMapPath(const fs::path& dir, int64_t index) {
  return dir / ("episode_" + std::to_string(index) + "_map.png");
}

std::string trajectoryJson(const EpisodeTrajectory& t) {
  Json j;
  j["episode_id"] = t.episode_id;
  j["index"] = t.index;
  j["odometry"] = t.odometry;
  j["ate"] = shortestDouble(t.ate);
  j["true"] = pathJson(t.truth);
  j["estimated"] = pathJson(t.estimated);
  j["dead_reckoned"] = pathJson(t.dead_reckoned);
  return j.dump() + "\n";
}

EpisodeTrajectory parseTrajectory(std::string_view text, const std::string& where) {
  const Json j = parseJson(text, where);
  const JsonFields f(j, "", where);
  constexpr std::string_view kKeys[] = {"episode_id", "index",     "odometry",     "ate",
                                        "true",       "estimated", "dead_reckoned"};
  f.onlyKeys(kKeys);
  EpisodeTrajectory t;
  t.episode_id = f.str("episode_id");
  t.index = f.integer("index", 0, std::numeric_limits<int64_t>::max());
  t.odometry = f.str("odometry");
  t.ate = f.flt("ate");
  t.truth = parsePath(f, "true");
  t.estimated = parsePath(f, "estimated");
  t.dead_reckoned = parsePath(f, "dead_reckoned");
  if (t.estimated.size() != t.truth.size() || t.dead_reckoned.size() != t.truth.size())
    throw Error(where, "the true, estimated and dead_reckoned paths differ in length");
  return t;
}

TrajectoryRecorder::TrajectoryRecorder(fs::path dir, std::set<int64_t> episodes, int32_t capacity)
    : dir_(std::move(dir)),
      episodes_(std::move(episodes)),
      slots_(static_cast<size_t>(capacity)),
      recording_(static_cast<size_t>(capacity), 0) {}

void TrajectoryRecorder::begin(const NavigationWorld& world, int32_t slot) {
  const auto s = static_cast<size_t>(slot);
  const int64_t index = world.episodeIndex(slot);
  recording_[s] = episodes_.contains(index) ? 1 : 0;
  if (recording_[s] == 0) return;
  EpisodeTrajectory& t = slots_[s];
  t.episode_id = world.episodeId(slot);
  t.index = index;
  t.odometry = std::string(toString(world.setup().config.odometry));
  t.truth.clear();
  t.estimated.clear();
  t.dead_reckoned.clear();
}

void TrajectoryRecorder::record(const NavigationWorld& world) {
  const Table& table = world.table();
  const std::span<const int32_t> active = table.get(kActive);
  const std::span<const Pose> truth = table.get(kTruePose);
  const std::span<const Pose> estimate = table.get(kEstimatedPose);
  const std::span<const Pose> dead_reckoned = table.get(kDeadReckonedPose);
  const auto plane = [](const Pose& p) { return Vec2f{p.position.x, p.position.z}; };
  for (size_t s = 0; s < slots_.size(); ++s) {
    if (recording_[s] == 0 || active[s] == 0) continue;
    slots_[s].truth.push_back(plane(truth[s]));
    slots_[s].estimated.push_back(plane(estimate[s]));
    slots_[s].dead_reckoned.push_back(plane(dead_reckoned[s]));
  }
}

void TrajectoryRecorder::finish(const NavigationWorld& world, int32_t slot,
                                const EpisodeResult& result) {
  const auto s = static_cast<size_t>(slot);
  if (recording_[s] == 0) return;
  recording_[s] = 0;
  EpisodeTrajectory& t = slots_[s];
  t.ate = result.ate;
  std::error_code ec;
  fs::create_directories(dir_, ec);
  if (ec) throw Error(dir_.string(), "cannot create the folder: " + ec.message());
  writeFileAtomically(trajectoryPath(dir_, t.index), trajectoryJson(t));
  if (world.slam() != nullptr) writeSlamMaps(world, slot, t, trajectoryMapPath(dir_, t.index));
}

}  // namespace cow
