#include "systems/metrics.hpp"

#include <algorithm>
#include <cmath>
#include <utility>

#include "components/action.hpp"
#include "components/actuation.hpp"
#include "components/episode.hpp"
#include "components/observation.hpp"
#include "components/odometry.hpp"
#include "components/pose.hpp"
#include "engine/error.hpp"

namespace cow {
namespace {

constexpr std::string_view kFailureNames[] = {
    "", "step_limit", "stopped_far", "stopped_not_visible", "unreachable", "invalid_start"};

float noNan(float d) { return std::isnan(d) ? kInfiniteDistance : d; }

}  // namespace

std::string_view toString(FailureReason reason) {
  return kFailureNames[static_cast<int32_t>(reason)];
}

std::string_view toString(PolicyFallback fallback) {
  constexpr std::string_view kNames[kPolicyFallbackCount] = {"retargets", "goal_frontiers",
                                                             "map_resets"};
  return kNames[static_cast<int32_t>(fallback)];
}

std::optional<FailureReason> failureReasonFromString(std::string_view name) {
  const auto* it = std::find(std::begin(kFailureNames), std::end(kFailureNames), name);
  if (it == std::end(kFailureNames)) return std::nullopt;
  return static_cast<FailureReason>(it - std::begin(kFailureNames));
}

bool cowSuccess(bool stopped, float goal_distance_m, bool goal_visible, float threshold_m) {
  return stopped && goal_visible && goal_distance_m <= threshold_m;  // NaN compares false
}

bool habitatSuccess(bool stopped, float view_point_geodesic_m, float threshold_m) {
  return stopped && view_point_geodesic_m < threshold_m;
}

float pathEfficiency(float geodesic_start_m, float path_length_m) {
  const float l = geodesic_start_m;
  if (!std::isfinite(l) || l < 0) return 0.0f;
  // std::max returns l for a NaN p; the guard keeps 0 / 0 (never moved, started at the goal).
  const float longest = std::max(l, path_length_m);
  return longest > 0 ? l / longest : 1.0f;
}

float spl(bool success, float geodesic_start_m, float path_length_m) {
  return success ? pathEfficiency(geodesic_start_m, path_length_m) : 0.0f;
}

float softSpl(float geodesic_end_m, float geodesic_start_m, float path_length_m) {
  const float d0 = geodesic_start_m, dt = geodesic_end_m;
  if (!std::isfinite(d0) || !std::isfinite(dt) || d0 < 0) return 0.0f;
  const float progress = d0 > 0 ? std::clamp(1.0f - dt / d0, 0.0f, 1.0f) : (dt <= 0 ? 1.0f : 0.0f);
  return progress * pathEfficiency(d0, path_length_m);
}

EpisodeResult evaluateEpisode(const EpisodeMeasurements& m, SuccessDefinition headline,
                              const SuccessThresholds& thresholds) {
  EpisodeResult r;
  r.episode_id = m.episode_id;
  r.index = m.index;
  r.scene = m.scene;
  r.category = m.category;
  r.steps = m.steps;
  r.path_length = m.path_length_m;
  r.geodesic_start = noNan(m.geodesic_start_m);
  r.distance_to_goal = noNan(m.geodesic_end_m);
  r.stopped = m.stopped;
  r.fallbacks = m.fallbacks;
  r.ate = m.steps > 0 ? std::sqrt(m.pose_error_squared_m2 / static_cast<float>(m.steps)) : 0.0f;
  r.action_success_rate =
      m.moves > 0 ? static_cast<float>(m.moves_succeeded) / static_cast<float>(m.moves) : 1.0f;
  if (m.invalid_start) {
    r.failure_reason = FailureReason::kInvalidStart;
    return r;
  }
  if (!std::isfinite(r.geodesic_start)) {
    // habitat-lab never samples such an episode; here it is kept, recorded and left out of
    // every mean (summarize()), so that a broken dataset shows instead of vanishing.
    r.failure_reason = FailureReason::kUnreachable;
    return r;
  }
  const float goal_distance = noNan(m.goal_distance_m);
  r.success_cow = cowSuccess(m.stopped, goal_distance, m.goal_visible, thresholds.cow_distance_m);
  r.success_habitat = habitatSuccess(m.stopped, r.distance_to_goal, thresholds.habitat_distance_m);
  const bool success = headline == SuccessDefinition::kCow ? r.success_cow : r.success_habitat;
  r.spl = spl(success, r.geodesic_start, r.path_length);
  r.soft_spl = softSpl(r.distance_to_goal, r.geodesic_start, r.path_length);
  if (success)
    r.failure_reason = FailureReason::kNone;
  else if (!m.stopped)
    r.failure_reason = FailureReason::kStepLimit;
  else if (headline == SuccessDefinition::kCow && goal_distance <= thresholds.cow_distance_m)
    r.failure_reason = FailureReason::kStoppedNotVisible;
  else
    r.failure_reason = FailureReason::kStoppedFar;
  return r;
}

void addMetricsColumns(Table& table) {
  table.add(kMetricPathLength);
  table.add(kMetricPreviousPosition);
  table.add(kMetricPoseErrorSquared);
  table.add(kMetricSteps);
  table.add(kMetricMoves);
  table.add(kMetricMovesSucceeded);
  std::span<float> start = table.add(kMetricStartGeodesic);
  std::fill(start.begin(), start.end(), kInfiniteDistance);
  table.add(kMetricEpisodeEnd);
  table.add(kMetricFallbacks, {kPolicyFallbackCount});
}

void resetEpisodeMetrics(Table& table, int32_t slot, float geodesic_start_m) {
  const auto s = static_cast<size_t>(slot);
  COW_ASSERT(slot >= 0 && slot < table.capacity());
  table.get(kMetricPathLength)[s] = 0.0f;
  table.get(kMetricPreviousPosition)[s] = table.get(kTruePose)[s].position;
  table.get(kMetricPoseErrorSquared)[s] = 0.0f;
  table.get(kMetricSteps)[s] = 0;
  table.get(kMetricMoves)[s] = 0;
  table.get(kMetricMovesSucceeded)[s] = 0;
  table.get(kMetricStartGeodesic)[s] = geodesic_start_m;
  table.get(kMetricEpisodeEnd)[s] = static_cast<int32_t>(EpisodeEnd::kRunning);
  const std::span<int32_t> fallbacks = table.slot(kMetricFallbacks, slot);
  std::fill(fallbacks.begin(), fallbacks.end(), 0);
}

int64_t metricsSystem(int32_t max_steps, Table& table) {
  const std::span<const int32_t> active = table.has(kActive.name)
                                              ? std::span<const int32_t>(table.get(kActive))
                                              : std::span<const int32_t>();
  const std::span<const int32_t> action = std::as_const(table).get(kAction);
  const std::span<const int32_t> action_success = std::as_const(table).get(kActionSuccess);
  const std::span<const Pose> pose = std::as_const(table).get(kTruePose);
  const std::span<float> path = table.get(kMetricPathLength);
  const std::span<Vec3f> previous = table.get(kMetricPreviousPosition);
  // The estimate the action was chosen from: act has moved the truth, odometry not yet the
  // estimate, so it pairs with the previous true position.
  const std::span<const Pose> estimate = table.has(kEstimatedPose.name)
                                             ? std::span<const Pose>(table.get(kEstimatedPose))
                                             : std::span<const Pose>();
  const std::span<float> pose_error = table.get(kMetricPoseErrorSquared);
  const std::span<int32_t> steps = table.get(kMetricSteps);
  const std::span<int32_t> moves = table.get(kMetricMoves);
  const std::span<int32_t> moves_succeeded = table.get(kMetricMovesSucceeded);
  const std::span<int32_t> end = table.get(kMetricEpisodeEnd);
  // A few additions per slot: a serial loop beats the cost of spreading it over threads.
  int64_t processed = 0;
  for (size_t s = 0; s < static_cast<size_t>(table.capacity()); ++s) {
    if (!active.empty() && active[s] == 0) continue;
    if (end[s] != static_cast<int32_t>(EpisodeEnd::kRunning)) continue;  // awaiting its refill
    if (action[s] == kNoAction) continue;  // a new episode: no action executed yet
    ++processed;
    ++steps[s];
    const bool stop = action[s] == static_cast<int32_t>(Action::kStop);
    if (!stop) {
      ++moves[s];
      moves_succeeded[s] += action_success[s] != 0 ? 1 : 0;
    }
    if (!estimate.empty()) {
      const float dx = estimate[s].position.x - previous[s].x;
      const float dz = estimate[s].position.z - previous[s].z;
      pose_error[s] += dx * dx + dz * dz;
    }
    path[s] += length(pose[s].position - previous[s]);
    previous[s] = pose[s].position;
    if (stop)
      end[s] = static_cast<int32_t>(EpisodeEnd::kStopped);
    else if (steps[s] >= max_steps)
      end[s] = static_cast<int32_t>(EpisodeEnd::kStepLimit);
  }
  return processed;
}

namespace {

// Horizontal distance from (x, z) to a box's footprint; 0 inside it.
float footprintDistance(const Aabb& box, float x, float z) {
  const float dx = std::max({box.lo.x - x, 0.0f, x - box.hi.x});
  const float dz = std::max({box.lo.z - z, 0.0f, z - box.hi.z});
  return std::sqrt(dx * dx + dz * dz);
}

}  // namespace

void measureEpisodeEnd(const Table& table, int32_t slot, const Scene& scene, const NavMesh& navmesh,
                       std::span<const ObjectGoal> goals, EpisodeMeasurements& m) {
  const Vec3f position = table.get(kTruePose)[static_cast<size_t>(slot)].position;
  std::vector<Vec3f> view_points;
  m.goal_distance_m = kInfiniteDistance;
  for (const ObjectGoal& goal : goals) {
    view_points.insert(view_points.end(), goal.view_points.begin(), goal.view_points.end());
    if (goal.object_id >= 1 && goal.object_id <= static_cast<int32_t>(scene.instances.size())) {
      const Aabb& box = scene.instances[static_cast<size_t>(goal.object_id - 1)].bounds;
      m.goal_distance_m =
          std::min(m.goal_distance_m, footprintDistance(box, position.x, position.z));
    }
  }
  NavQuery query(navmesh);
  m.geodesic_end_m =
      view_points.empty() ? kInfiniteDistance : query.geodesicDistanceToAny(position, view_points);
  const std::span<const InstanceId> seen = table.slot(kInstance, slot);
  m.goal_visible = false;
  for (const ObjectGoal& goal : goals) {
    if (std::find(seen.begin(), seen.end(), goal.object_id) != seen.end()) {
      m.goal_visible = true;
      break;
    }
  }
}

EpisodeMeasurements measurementsFromSlot(const Table& table, int32_t slot) {
  COW_ASSERT(slot >= 0 && slot < table.capacity());
  const auto s = static_cast<size_t>(slot);
  EpisodeMeasurements m;
  m.stopped = table.get(kMetricEpisodeEnd)[s] == static_cast<int32_t>(EpisodeEnd::kStopped);
  m.invalid_start =
      table.get(kMetricEpisodeEnd)[s] == static_cast<int32_t>(EpisodeEnd::kInvalidStart);
  m.steps = table.get(kMetricSteps)[s];
  m.moves = table.get(kMetricMoves)[s];
  m.moves_succeeded = table.get(kMetricMovesSucceeded)[s];
  m.path_length_m = table.get(kMetricPathLength)[s];
  m.pose_error_squared_m2 = table.get(kMetricPoseErrorSquared)[s];
  m.geodesic_start_m = table.get(kMetricStartGeodesic)[s];
  const std::span<const int32_t> fallbacks = table.slot(kMetricFallbacks, slot);
  std::copy(fallbacks.begin(), fallbacks.end(), m.fallbacks.begin());
  return m;
}

}  // namespace cow
