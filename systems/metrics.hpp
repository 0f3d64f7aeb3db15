// ObjectNav metrics of one episode: Success under CoW's and Habitat's definitions, SPL, SoftSPL,
// distance to goal, steps, action success; the per-slot accumulation system that gathers them
// tick by tick; and the per-episode result record (its episodes.jsonl line: io/episodes.hpp).
//
// Definitions, as the field computes them:
// - Success, CoW / RoboTHOR (Gadre et al. 2022; Deitke et al. 2020): STOP called with a goal
//   instance within 1.0 m (inclusive) and visible.
// - Success, Habitat ObjectNav (Batra et al. 2020; habitat-lab's Success measure): STOP called
//   with the geodesic distance to the nearest goal view point strictly below 0.1 m.
// - SPL (Anderson et al. 2018): S * l / max(l, p), l = geodesic start distance to the nearest
//   view point, p = path length walked (sum of true-pose displacements).
// - SoftSPL (Datta et al. 2021, "Integrating Egocentric Localization for More Realistic
//   Point-Goal Navigation Agents"; habitat-lab's SoftSPL measure): max(0, 1 - d_T / d_0) *
//   l / max(l, p), with d_0 = l the geodesic start distance and d_T the geodesic distance to
//   the nearest view point at the end. It needs no STOP.
// An episode that ends at the step limit without STOP fails under both definitions.
#pragma once

#include <cstdint>
#include <limits>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "components/metrics.hpp"
#include "engine/config.hpp"
#include "engine/table.hpp"
#include "scenes/episodes.hpp"
#include "scenes/navmesh.hpp"
#include "scenes/scene.hpp"

namespace cow {

inline constexpr float kInfiniteDistance = std::numeric_limits<float>::infinity();

// The headline success definition (SuccessDefinition, toString) is a config field:
// engine/config.hpp's headline_success.

// Config's success_distance_m and habitat_success_distance_m (the defaults are the field's).
struct SuccessThresholds {
  float cow_distance_m = 1.0f;      // to the nearest goal instance, inclusive
  float habitat_distance_m = 0.1f;  // geodesic to the nearest view point, exclusive
};

// Why an episode failed under the headline definition; kNone when it succeeded.
enum class FailureReason : int32_t {
  kNone = 0,
  kStepLimit = 1,          // never called STOP
  kStoppedFar = 2,         // STOP too far from the goal
  kStoppedNotVisible = 3,  // STOP close enough, but no goal instance in view (CoW only)
  kUnreachable = 4,        // no path from the start to any view point: excluded from means
  kInvalidStart = 5,       // the start is outside the house or off its floor: excluded too
};
std::string_view toString(FailureReason reason);  // "", "step_limit", "stopped_far", ...
// The reason toString names; nullopt for any other name.
std::optional<FailureReason> failureReasonFromString(std::string_view name);
// A result line's key for a fallback count: "retargets", "goal_frontiers", "map_resets".
std::string_view toString(PolicyFallback fallback);

// The pure metric functions. Distances in metres; a non-finite distance means "no path".
bool cowSuccess(bool stopped, float goal_distance_m, bool goal_visible,
                float threshold_m = SuccessThresholds{}.cow_distance_m);
bool habitatSuccess(bool stopped, float view_point_geodesic_m,
                    float threshold_m = SuccessThresholds{}.habitat_distance_m);
// l / max(l, p): 1 for p <= l (numeric error can make p < l), 0 when l is not finite; l = 0
// with p = 0 (started on a view point, never moved) counts as 1.
float pathEfficiency(float geodesic_start_m, float path_length_m);
// success * pathEfficiency(l, p).
float spl(bool success, float geodesic_start_m, float path_length_m);
// max(0, 1 - d_T / d_0) * pathEfficiency(d_0, p); 0 when d_0 or d_T is not finite. With
// d_0 = 0 the progress term is 1 if d_T = 0, else 0 (habitat-lab divides by zero there).
float softSpl(float geodesic_end_m, float geodesic_start_m, float path_length_m);

// What the caller measured when an episode ended: the slot's accumulators
// (measurementsFromSlot) plus the goal queries it alone can make (navmesh, instance image).
struct EpisodeMeasurements {
  int64_t index = -1;      // the episode's position in its dataset (EpisodeResult::index)
  std::string episode_id;  // the dataset's own id
  std::string scene;
  std::string category;
  bool stopped = false;                        // the episode ended by STOP
  int32_t steps = 0;                           // actions executed, STOP included
  int32_t moves = 0;                           // actions other than STOP
  int32_t moves_succeeded = 0;                 // of those, the ones kActionSuccess marked
  float path_length_m = 0;                     // p
  float pose_error_squared_m2 = 0;             // kMetricPoseErrorSquared
  float geodesic_start_m = kInfiniteDistance;  // l = d_0, to the nearest view point
  float geodesic_end_m = kInfiniteDistance;    // d_T, from the final position
  float goal_distance_m = kInfiniteDistance;   // final position to the nearest goal instance
  bool goal_visible = false;                   // a goal instance in the final view
  bool invalid_start = false;                  // EpisodeEnd::kInvalidStart: nothing was run
  PolicyFallbackCounts fallbacks{};            // kMetricFallbacks
};

// One finished episode, as episodes.jsonl records it.
struct EpisodeResult {
  std::string episode_id;  // the dataset's own id (habitat-lab's episode_id), to join results on
  int64_t index = -1;      // position in the dataset: keys the random streams and --resume
  std::string scene;
  std::string category;
  bool success_cow = false;
  bool success_habitat = false;
  float spl = 0;  // with the headline success
  float soft_spl = 0;
  float distance_to_goal = 0;  // d_T, metres; +inf (null in JSON) when there is no path
  int32_t steps = 0;
  float path_length = 0;          // metres
  float geodesic_start = 0;       // l, metres; +inf (null in JSON) when unreachable
  float action_success_rate = 1;  // moves_succeeded / moves; 1 with no moves (none failed)
  // Absolute trajectory error: the RMSE, over the steps, of the horizontal position the agent
  // believed it acted from against its true one, metres (0 with odometry=true-pose).
  float ate = 0;
  bool stopped = false;
  FailureReason failure_reason = FailureReason::kNone;
  PolicyFallbackCounts fallbacks{};  // how often the policy fell back, by PolicyFallback

  // No path from the start (unreachable, or an invalid start): recorded, left out of every mean.
  bool unreachable() const {
    return failure_reason == FailureReason::kUnreachable ||
           failure_reason == FailureReason::kInvalidStart;
  }
  bool operator==(const EpisodeResult&) const = default;
};

// The metrics of one episode. NaN distances are treated as +inf (no path).
EpisodeResult evaluateEpisode(const EpisodeMeasurements& m, SuccessDefinition headline,
                              const SuccessThresholds& thresholds = {});

// The accumulation system.
// Adds the components/metrics.hpp columns (all zero, episodes "running").
void addMetricsColumns(Table& table);
// Starts `slot`'s episode: zero counters, previous position = the slot's current kTruePose
// (set the start pose first), start geodesic l (metres, +inf when unreachable).
void resetEpisodeMetrics(Table& table, int32_t slot, float geodesic_start_m);
// Once per tick after act, for every active slot still running whose kAction is an action (not
// kNoAction, a new episode's first tick): steps += 1; for an action other
// than STOP moves += 1 and moves_succeeded += kActionSuccess; path length += |true position -
// previous|, and the squared horizontal distance from kEstimatedPose (when the table has it) to
// that previous position, the instant the action was chosen at; then the episode ends
// (kMetricEpisodeEnd) by STOP, or by the step limit when steps reaches max_steps. Reads kActive
// (absent: every slot), kAction, kActionSuccess, kTruePose, kEstimatedPose.
// Allocation-free. Returns the slots processed.
int64_t metricsSystem(int32_t max_steps, Table& table);
// The slot's accumulators as measurements (stopped, steps, moves, path length, start geodesic);
// the caller adds the ids and names, and measureEpisodeEnd the goal queries.
EpisodeMeasurements measurementsFromSlot(const Table& table, int32_t slot);

// Where the episode in `slot` ended, against its goals (instances of `scene`): the horizontal
// distance from the true position to the nearest goal instance's footprint (0 inside it),
// the geodesic distance on `navmesh` to the nearest goal view point (+inf without any), and
// whether a goal instance is in the last frame (kInstance), which STOP, not moving, was called
// at. Goal ids outside the scene's instances are ignored.
void measureEpisodeEnd(const Table& table, int32_t slot, const Scene& scene, const NavMesh& navmesh,
                       std::span<const ObjectGoal> goals, EpisodeMeasurements& m);

}  // namespace cow
