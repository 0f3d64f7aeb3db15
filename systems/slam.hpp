// The slam system (odometry=slam): corrects each slot's dead-reckoned kEstimatedPose and its map.
// Per slot, a keyframe is taken whenever the estimate has moved keyframe_m or turned
// keyframe_deg since the last one; its scan (the frame's free-space ray columns, see
// systems/mapping.hpp ScanColumn) is aligned against the local map, the obstacle points of the
// last local_keyframes keyframes, by point-to-line ICP (slam/scan_matcher.hpp) from the
// dead-reckoned guess. The keyframe becomes a node of the slot's SE(2) pose graph
// (slam/pose_graph.hpp) with an odometry edge and, when the match is trusted and its shift of
// the guess plausible (match_gate_chi2), a scan-match edge from the previous keyframe. An earlier
// keyframe nearby (within loop_radius_m, facing within loop_turn_deg, at least loop_separation
// keyframes back) is matched too; a trusted match closes the loop: the graph is optimised
// (Levenberg-Marquardt, CHOLMOD), every keyframe takes its corrected pose, and when one moved by
// more than half a map cell the slot's map is rebuilt from the keyframes' scans at their corrected
// poses (at most once every rebuild_every keyframes, which bounds the cost). The estimate continues
// from the corrected last keyframe. Slots are independent (own graph, scans and buffers) and run in
// parallel; buffers are sized at the first episode, so a warm slot allocates only when its graph
// grows.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "components/camera.hpp"
#include "engine/table.hpp"
#include "slam/pose_graph.hpp"
#include "slam/scan_matcher.hpp"
#include "systems/mapping.hpp"

namespace cow {

struct SlamConfig {
  float keyframe_m = 0.2f;
  float keyframe_deg = 20.0f;
  int32_t local_keyframes = 3;
  // Every scan_stride-th column's point is matched (the reference keeps all of its keyframes'):
  // matching costs the product of the two counts, and half the points still pin the pose.
  int32_t scan_stride = 2;
  float loop_radius_m = 1.0f;
  float loop_turn_deg = 45.0f;
  int32_t loop_separation = 20;
  int32_t loop_every = 8;     // keyframes between loop closure attempts
  int32_t rebuild_every = 8;  // keyframes between map rebuilds
  // Levenberg-Marquardt iterations per loop closure: the graph starts near its optimum (one
  // new edge), so a few suffice.
  int32_t optimize_iterations = 6;
  int32_t max_keyframes = 1024;  // per episode; beyond it the estimate is dead reckoning
  // The dead-reckoned guess's standard deviation, the local match's prior and the odometry
  // edge's: a floor plus a share of the motion since the last keyframe (a turn in place does not
  // move the body, so its guess is trusted for position; a step may slide).
  double odometry_sigma_m = 0.02, odometry_sigma_per_m = 0.2;
  double odometry_sigma_rad = 0.01, odometry_sigma_per_rad = 0.05, odometry_sigma_rad_per_m = 0.05;
  // A correction smaller than this (of the guess by the local match, of the estimate by a loop)
  // is below what matching resolves (a few millimetres, a tenth of a degree on noiseless frames):
  // the estimate is kept, so matching adds no jitter of its own.
  double min_correction_m = 0.004, min_correction_rad = 0.0015;
  // A local match whose correction of the guess is unlikely under the guess's standard
  // deviations (squared Mahalanobis distance above this: chi-square, 3 degrees of freedom, 99%)
  // is taken for a wrong local minimum (in a spin, a wall matched to its neighbour) and the
  // guess stands: a low residual alone cannot tell a repeated structure from the right one.
  double match_gate_chi2 = 11.34;
  // A loop closure's correction larger than this is taken for a wrong match.
  double loop_max_correction_m = 0.6, loop_max_correction_rad = 0.35;
  slam::MatchConfig match;
};

// Throws cow::Error("slam", ...) for non-positive thresholds or counts.
void checkSlamConfig(const SlamConfig& config);

// What a slot's slam did this episode, for the run log and the tests.
struct SlamStats {
  int32_t keyframes = 0;
  int32_t trusted_matches = 0;  // keyframes whose scan match was trusted
  int32_t loop_closures = 0;
  int32_t rebuilds = 0;
};

// A pose of the map's plane for the graph: (x, z) and the heading of the forward direction.
slam::Pose2 toPose2(const Pose& pose);
Pose fromPose2(const slam::Pose2& pose, float floor_y);

class SlamSystem {
 public:
  SlamSystem(const SlamConfig& config, const Camera& camera, const MappingConfig& mapping,
             int32_t capacity);
  ~SlamSystem();
  SlamSystem(const SlamSystem&) = delete;
  SlamSystem& operator=(const SlamSystem&) = delete;

  // Starts a slot's episode: no keyframe yet (the first frame becomes keyframe 0).
  void start(int32_t slot);
  // Every active slot (kActive; absent: all): reads kDepth, kSaliency (when present),
  // kDeadReckonedPose, kMapResetRequest (keyframes before a reset are not fused again); writes
  // kEstimatedPose and, on a rebuild, the slot's map. Run after odometry and localize, before
  // mapping.
  void run(Table& table);

  const SlamStats& stats(int32_t slot) const;

  // Which poses keyframes are placed at when fused again.
  enum class KeyframePoses { kCorrected, kDeadReckoned };
  // The slot's map made again from its keyframes' scans, the ones since the last map reset,
  // each at its corrected pose (the graph's) or at the pose dead reckoning gave it when it was
  // taken (kDeadReckonedPose): the same data with and without correction, side by side. Into
  // `map_slot` of `maps` (a table with the map columns, whose kMapOrigin the caller sets, as
  // the slot's), reset first. For an episode that ended, before its slot starts another.
  void fuseKeyframes(int32_t slot, KeyframePoses poses, Table& maps, int32_t map_slot) const;

 private:
  struct Slot;
  SlamConfig config_;
  Camera camera_;
  MappingConfig mapping_;
  std::vector<float> slopes_;  // per scan column: scanColumnSlope
  std::vector<std::unique_ptr<Slot>> slots_;
};

}  // namespace cow
