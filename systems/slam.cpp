#include "systems/slam.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <string>
#include <vector>

#include "components/episode.hpp"
#include "components/map.hpp"
#include "components/observation.hpp"
#include "components/odometry.hpp"
#include "components/saliency.hpp"
#include "engine/error.hpp"
#include "engine/trace.hpp"
#include "systems/act.hpp"

namespace cow {
namespace {

double radians(double deg) { return deg * (std::numbers::pi / 180.0); }

double distance(const slam::Pose2& a, const slam::Pose2& b) {
  return std::hypot(a.x - b.x, a.y - b.y);
}

double turn(const slam::Pose2& a, const slam::Pose2& b) {
  return std::abs(std::remainder(a.theta - b.theta, 2.0 * std::numbers::pi));
}

}  // namespace

slam::Pose2 toPose2(const Pose& pose) {
  // forwardOf(yaw) = (-sin yaw, -cos yaw) in (x, z) is (cos theta, sin theta) for
  // theta = -yaw - pi/2; the frame's second axis is then the camera's right.
  return {pose.position.x, pose.position.z,
          std::remainder(-pose.yaw - std::numbers::pi / 2, 2.0 * std::numbers::pi)};
}

Pose fromPose2(const slam::Pose2& pose, float floor_y) {
  return {Vec3f{static_cast<float>(pose.x), floor_y, static_cast<float>(pose.y)},
          wrapYaw(static_cast<float>(-pose.theta - std::numbers::pi / 2))};
}

void checkSlamConfig(const SlamConfig& config) {
  const auto fail = [](const std::string& what) { throw Error("slam", what); };
  if (!(config.keyframe_m > 0) || !(config.keyframe_deg > 0))
    fail("keyframe thresholds must be positive");
  if (config.local_keyframes < 1 || config.scan_stride < 1 || config.loop_separation < 1 ||
      config.loop_every < 1 || config.rebuild_every < 1 || config.max_keyframes < 2)
    fail("keyframe counts must be positive (at least 2 keyframes)");
  if (!(config.loop_radius_m > 0) || !(config.loop_turn_deg > 0))
    fail("loop closure radius and turn must be positive");
  if (!(config.odometry_sigma_m > 0) || !(config.odometry_sigma_rad > 0) ||
      !(config.odometry_sigma_per_m >= 0) || !(config.odometry_sigma_per_rad >= 0) ||
      !(config.odometry_sigma_rad_per_m >= 0))
    fail("odometry standard deviations must be positive");
  if (!(config.match_gate_chi2 > 0)) fail("the match gate must be positive");
}

struct SlamSystem::Slot {
  slam::PoseGraph graph;
  slam::ScanMatcher matcher;
  std::vector<ScanColumn> scans;    // [keyframes, columns]
  std::vector<slam::Pose2> fused;   // the pose each keyframe's scan is in the map at
  std::vector<Pose> dead_reckoned;  // kDeadReckonedPose when each keyframe was taken
  slam::ScanPoints current;         // this frame's obstacle points, in its own frame
  std::vector<float> run_x, run_y;  // one keyframe's obstacle points, in the map's frame
  slam::Pose2 anchor;               // the estimate as written at the last keyframe
  int32_t map_first = 0;            // the first keyframe the map still holds
  int32_t last_loop = std::numeric_limits<int32_t>::min() / 2;
  int32_t last_rebuild = 0;
  bool rebuild_due = false;
  SlamStats stats;

  explicit Slot(const slam::MatchConfig& match) : matcher(match) {}
  int32_t count() const { return graph.nodeCount(); }
};

SlamSystem::SlamSystem(const SlamConfig& config, const Camera& camera, const MappingConfig& mapping,
                       int32_t capacity)
    : config_(config), camera_(camera), mapping_(mapping) {
  checkSlamConfig(config);
  slopes_.resize(static_cast<size_t>(scanColumnCount(camera, mapping)));
  for (size_t k = 0; k < slopes_.size(); ++k)
    slopes_[k] = scanColumnSlope(camera, mapping, static_cast<int32_t>(k));
  slots_.reserve(static_cast<size_t>(capacity));
  for (int32_t s = 0; s < capacity; ++s) slots_.push_back(std::make_unique<Slot>(config.match));
}

SlamSystem::~SlamSystem() = default;

void SlamSystem::start(int32_t slot) {
  Slot& st = *slots_[static_cast<size_t>(slot)];
  st.graph.clear();
  st.scans.clear();
  st.fused.clear();
  st.dead_reckoned.clear();
  st.map_first = 0;
  st.last_loop = std::numeric_limits<int32_t>::min() / 2;
  st.last_rebuild = 0;
  st.rebuild_due = false;
  st.stats = {};
}

const SlamStats& SlamSystem::stats(int32_t slot) const {
  return slots_[static_cast<size_t>(slot)]->stats;
}

void SlamSystem::fuseKeyframes(int32_t slot, KeyframePoses poses, Table& maps,
                               int32_t map_slot) const {
  const Slot& st = *slots_[static_cast<size_t>(slot)];
  const auto columns = static_cast<size_t>(slopes_.size());
  resetSlotMap(maps, map_slot);
  for (int32_t k = st.map_first; k < st.count(); ++k) {
    const Pose& at = st.dead_reckoned[static_cast<size_t>(k)];
    const Pose pose =
        poses == KeyframePoses::kCorrected ? fromPose2(st.graph.pose(k), at.position.y) : at;
    fuseScan(
        camera_, mapping_,
        std::span<const ScanColumn>(st.scans.data() + static_cast<size_t>(k) * columns, columns),
        pose, maps, map_slot);
  }
}

void SlamSystem::run(Table& table) {
  const int32_t columns = static_cast<int32_t>(slopes_.size());
  const std::vector<float>& slopes = slopes_;
  const int64_t pixels = static_cast<int64_t>(camera_.width) * camera_.height;
  COW_ASSERT(table.info(kDepth.name).elements_per_slot == pixels);
  const int32_t* active = table.has(kActive.name) ? table.get(kActive).data() : nullptr;
  const float* depth = table.get(kDepth).data();
  const float* saliency = table.has(kSaliency.name) ? table.get(kSaliency).data() : nullptr;
  const int32_t* reset_requests = table.get(kMapResetRequest).data();
  Pose* estimates = table.get(kEstimatedPose).data();
  const Pose* dead_reckoned_poses = table.get(kDeadReckonedPose).data();
  const double keyframe_rad = radians(config_.keyframe_deg);
  const double loop_turn_rad = radians(config_.loop_turn_deg);
  // Half a cell at the map's edge of view (5 m): a keyframe moved less is where it was.
  const double moved_m = 0.5 * mapping_.grid.cell_m, moved_rad = moved_m / 5.0;

  // Adds keyframe k's obstacle points, placed at `at`, to the matcher's reference.
  const auto keyframePoints = [&](Slot& st, int32_t k, const slam::Pose2& at) {
    st.run_x.clear();
    st.run_y.clear();
    const double c = std::cos(at.theta), s = std::sin(at.theta);
    const ScanColumn* scan = st.scans.data() + static_cast<size_t>(k) * columns;
    for (int32_t i = 0; i < columns; ++i) {
      if (scan[i].obstacle_mm == 0) continue;
      const double d = scan[i].obstacle_mm * 0.001, lateral = d * slopes[static_cast<size_t>(i)];
      st.run_x.push_back(static_cast<float>(at.x + c * d - s * lateral));
      st.run_y.push_back(static_cast<float>(at.y + s * d + c * lateral));
    }
    st.matcher.addReferenceRun(st.run_x.data(), st.run_y.data(),
                               static_cast<int32_t>(st.run_x.size()));
  };

  const auto rebuild = [&](Slot& st, int32_t slot, float floor_y) {
    resetSlotMap(table, slot);
    const int32_t newest = st.count() - 1;  // the current frame: mapping fuses it in full
    for (int32_t k = st.map_first; k < newest; ++k) {
      const slam::Pose2 pose = st.graph.pose(k);
      fuseScan(camera_, mapping_,
               std::span<const ScanColumn>(st.scans.data() + static_cast<size_t>(k) * columns,
                                           static_cast<size_t>(columns)),
               fromPose2(pose, floor_y), table, slot);
      st.fused[static_cast<size_t>(k)] = pose;
    }
    st.fused[static_cast<size_t>(newest)] = st.graph.pose(newest);
    st.last_rebuild = newest;
    st.rebuild_due = false;
    ++st.stats.rebuilds;
  };

  const auto significant = [&](const slam::Pose2& correction) {
    return std::hypot(correction.x, correction.y) >= config_.min_correction_m ||
           std::abs(correction.theta) >= config_.min_correction_rad;
  };

  const auto runSlot = [&](int32_t slot) {
    Slot& st = *slots_[static_cast<size_t>(slot)];
    Pose& estimate = estimates[slot];
    const slam::Pose2 guess = toPose2(estimate);
    if (reset_requests[slot] != 0) st.map_first = st.count();  // mapping forgets the map
    if (st.count() > 0) {
      const slam::Pose2 moved = slam::between(st.anchor, guess);
      if (std::hypot(moved.x, moved.y) < config_.keyframe_m && std::abs(moved.theta) < keyframe_rad)
        return;  // no keyframe: the dead-reckoned estimate stands
      if (st.count() >= config_.max_keyframes) return;
    }

    // The frame's scan, and its obstacle points in its own frame.
    const int32_t k = st.count();
    st.scans.resize(static_cast<size_t>(k + 1) * columns);
    const std::span<ScanColumn> scan(st.scans.data() + static_cast<size_t>(k) * columns,
                                     static_cast<size_t>(columns));
    const size_t image = static_cast<size_t>(slot) * pixels;
    scanFrame(camera_, mapping_, depth + image, saliency != nullptr ? saliency + image : nullptr,
              scan);
    st.current.clear();
    for (int32_t i = 0; i < columns; i += config_.scan_stride) {
      if (scan[static_cast<size_t>(i)].obstacle_mm == 0) continue;
      const float d = scan[static_cast<size_t>(i)].obstacle_mm * 0.001f;
      st.current.push(d, d * slopes[static_cast<size_t>(i)]);
    }

    slam::Pose2 pose = guess;
    bool corrected = false;  // else the dead-reckoned estimate stands as it is
    if (k > 0) {
      // Scan to local map: the last keyframes' points where the graph has them now.
      st.matcher.clearReference();
      for (int32_t j = std::max(0, k - config_.local_keyframes); j < k; ++j)
        keyframePoints(st, j, st.graph.pose(j));
      const slam::Pose2 motion = slam::between(st.anchor, guess);
      const double travelled = std::hypot(motion.x, motion.y);
      const double sigma_m = config_.odometry_sigma_m + config_.odometry_sigma_per_m * travelled;
      const double sigma_rad = config_.odometry_sigma_rad +
                               config_.odometry_sigma_per_rad * std::abs(motion.theta) +
                               config_.odometry_sigma_rad_per_m * travelled;
      Eigen::Matrix3d odometry_information = Eigen::Matrix3d::Zero();
      odometry_information(0, 0) = odometry_information(1, 1) = 1.0 / (sigma_m * sigma_m);
      odometry_information(2, 2) = 1.0 / (sigma_rad * sigma_rad);
      const slam::MatchResult local = st.matcher.match(st.current, guess, sigma_m, sigma_rad);
      const slam::Pose2 previous = st.graph.pose(k - 1);
      const slam::Pose2 dead_reckoned = slam::compose(previous, motion);
      // A trusted match is used only when its shift of the guess is plausible under the prior.
      const slam::Pose2 shift = slam::between(dead_reckoned, local.pose);
      const double innovation = (shift.x * shift.x + shift.y * shift.y) / (sigma_m * sigma_m) +
                                shift.theta * shift.theta / (sigma_rad * sigma_rad);
      const bool plausible = local.trusted && innovation <= config_.match_gate_chi2;
      corrected = plausible && significant(shift);
      pose = corrected ? local.pose : dead_reckoned;
      st.graph.addNode(pose);
      st.graph.addEdge({k - 1, k, motion, odometry_information});
      if (plausible) {
        st.graph.addEdge({k - 1, k, slam::between(previous, local.pose), local.information});
        ++st.stats.trusted_matches;
      }

      // A loop: the nearest earlier keyframe facing the same way, far enough back.
      int32_t candidate = -1;
      double nearest = config_.loop_radius_m;
      if (k - st.last_loop >= config_.loop_every)
        for (int32_t j = 0; j + config_.loop_separation <= k; ++j) {
          const slam::Pose2 at = st.graph.pose(j);
          const double d = distance(at, pose);
          if (d < nearest && turn(at, pose) < loop_turn_rad) {
            nearest = d;
            candidate = j;
          }
        }
      if (candidate >= 0) {
        st.matcher.clearReference();
        for (int32_t j = std::max(0, candidate - 1); j <= std::min(k - 1, candidate + 1); ++j)
          keyframePoints(st, j, st.graph.pose(j));
        const slam::MatchResult loop = st.matcher.match(st.current, pose);
        const slam::Pose2 correction = slam::between(pose, loop.pose);
        st.last_loop = k;
        if (loop.trusted && significant(correction) &&
            std::hypot(correction.x, correction.y) <= config_.loop_max_correction_m &&
            std::abs(correction.theta) <= config_.loop_max_correction_rad) {
          st.graph.addEdge(
              {candidate, k, slam::between(st.graph.pose(candidate), loop.pose), loop.information});
          st.graph.optimize(config_.optimize_iterations, 1e-5);
          pose = st.graph.pose(k);
          corrected = true;
          ++st.stats.loop_closures;
          for (int32_t j = st.map_first; j < k && !st.rebuild_due; ++j) {
            const slam::Pose2 now = st.graph.pose(j), then = st.fused[static_cast<size_t>(j)];
            st.rebuild_due = distance(now, then) > moved_m || turn(now, then) > moved_rad;
          }
        }
      }
    } else {
      st.graph.addNode(guess);
    }
    st.fused.push_back(pose);
    st.dead_reckoned.push_back(dead_reckoned_poses[slot]);
    ++st.stats.keyframes;

    if (corrected) estimate = fromPose2(pose, estimate.position.y);
    st.anchor = toPose2(estimate);
    if (st.rebuild_due && k - st.last_rebuild >= config_.rebuild_every && reset_requests[slot] == 0)
      rebuild(st, slot, estimate.position.y);
  };

  // One slot per task: a keyframe's matches take tens of microseconds or more.
  tbb::parallel_for(tbb::blocked_range<int32_t>(0, table.capacity(), 1),
                    traced([&](const tbb::blocked_range<int32_t>& range) {
                      for (int32_t s = range.begin(); s < range.end(); ++s)
                        if (active == nullptr || active[s] != 0) runSlot(s);
                    }));
}

}  // namespace cow
