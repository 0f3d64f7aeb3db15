// Trajectories of selected episodes, for the report's drift section: per step, the true
// position, the estimate the agent acted from and what dead reckoning alone would believe
// (kDeadReckonedPose), written when the episode ends as RUN/trajectories/episode_<index>.json.
// With odometry=slam also episode_<index>_map.png: the episode's keyframes fused into a map at
// their dead-reckoned poses (left) and at their corrected ones (right), each with its path and
// the true one.
//
// The recorder only reads the world, so recording cannot change any result.
#pragma once

#include <cstdint>
#include <filesystem>
#include <set>
#include <string>
#include <string_view>
#include <vector>

#include "engine/math.hpp"
#include "run/world.hpp"
#include "systems/metrics.hpp"

namespace cow {

// One episode's positions on the floor plane (x, z), metres, one per step: the instant each
// action was chosen at (the instants the episode's ATE is over).
struct EpisodeTrajectory {
  std::string episode_id;
  int64_t index = -1;
  std::string odometry;  // toString(OdometryMode)
  float ate = 0;         // EpisodeResult::ate
  std::vector<Vec2f> truth, estimated, dead_reckoned;
};

// The file names, by the episode's position in its dataset.
std::filesystem::path trajectoryPath(const std::filesystem::path& dir, int64_t index);
std::filesystem::path trajectoryMapPath(const std::filesystem::path& dir, int64_t index);

// {"episode_id", "index", "odometry", "ate", "true": [[x, z]...], "estimated": [...],
// "dead_reckoned": [...]}, positions to 0.1 mm.
std::string trajectoryJson(const EpisodeTrajectory& trajectory);
// The inverse; cow::Error(where, ...) for a malformed file (the three paths must be as long).
EpisodeTrajectory parseTrajectory(std::string_view text, const std::string& where);

class TrajectoryRecorder {
 public:
  // Records the episodes whose indices are in `episodes` into `dir` (created on the first).
  TrajectoryRecorder(std::filesystem::path dir, std::set<int64_t> episodes, int32_t capacity);

  // Right after world.start(slot, ...): starts the slot's trajectory when it is selected.
  void begin(const NavigationWorld& world, int32_t slot);
  // After each whole tick: a point for every active slot being recorded.
  void record(const NavigationWorld& world);
  // After world.finish(slot) returned `result`, before the slot starts another episode (the
  // map and the slam keyframes are still the episode's): writes its files. cow::Error naming
  // the file when one cannot be written.
  void finish(const NavigationWorld& world, int32_t slot, const EpisodeResult& result);

 private:
  std::filesystem::path dir_;
  std::set<int64_t> episodes_;
  std::vector<EpisodeTrajectory> slots_;
  std::vector<char> recording_;
};

}  // namespace cow
