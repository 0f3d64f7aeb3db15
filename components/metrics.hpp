// Per-slot accumulators of the running episode's metrics, kept by metricsSystem (after act) and
// read when the episode ends (systems/metrics.hpp). Reset when a slot starts an episode.
#pragma once

#include <array>
#include <cstdint>

#include "engine/math.hpp"
#include "engine/table.hpp"

namespace cow {

// How the slot's episode stands; set by metricsSystem on the tick the episode ends.
// kInvalidStart: the start is not in the house or not on its floor; the episode ends before its
// first step, recorded (FailureReason::kInvalidStart) and never simulated.
enum class EpisodeEnd : int32_t { kRunning = 0, kStopped = 1, kStepLimit = 2, kInvalidStart = 3 };

// Metres walked: the sum of true-pose displacements (3-D, tick to tick), habitat's path length p.
inline constexpr ColumnKey<float> kMetricPathLength{"metric_path_length"};
// True position at the end of the previous tick, for the next displacement.
inline constexpr ColumnKey<Vec3f> kMetricPreviousPosition{"metric_previous_position"};
// The squared horizontal error of the pose estimate the agent acted from, summed over its
// steps (kEstimatedPose against the true position of the same instant), metres^2: the episode's
// absolute trajectory error is sqrt(sum / steps).
inline constexpr ColumnKey<float> kMetricPoseErrorSquared{"metric_pose_error_squared"};
// Actions executed, STOP included (habitat's num_steps).
inline constexpr ColumnKey<int32_t> kMetricSteps{"metric_steps"};
// Movement actions executed (every action but STOP) and how many of them kActionSuccess marked.
inline constexpr ColumnKey<int32_t> kMetricMoves{"metric_moves"};
inline constexpr ColumnKey<int32_t> kMetricMovesSucceeded{"metric_moves_succeeded"};
// Geodesic distance from the start to the nearest goal view point, metres; +inf: unreachable.
inline constexpr ColumnKey<float> kMetricStartGeodesic{"metric_start_geodesic"};
// int32_t EpisodeEnd.
inline constexpr ColumnKey<int32_t> kMetricEpisodeEnd{"metric_episode_end"};

// The fallbacks a policy took this episode, counted by the policy (one that has none leaves
// them 0) and recorded in the result line, so that a run shows how often a plan failed.
enum class PolicyFallback : int32_t {
  kRetarget = 0,      // the goal target turned out impassable and was derived again
  kGoalFrontier = 1,  // no path to the goal target: heading for the frontier nearest the goal
  kMapReset = 2,      // nothing reachable: the map was forgotten and the agent spun again
};
inline constexpr int32_t kPolicyFallbackCount = 3;
using PolicyFallbackCounts = std::array<int32_t, kPolicyFallbackCount>;
// [kPolicyFallbackCount] int32, indexed by PolicyFallback.
inline constexpr ColumnKey<int32_t> kMetricFallbacks{"metric_fallbacks"};

}  // namespace cow
