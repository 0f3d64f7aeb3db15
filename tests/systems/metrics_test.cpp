#include "systems/metrics.hpp"

#include <gtest/gtest.h>

#include <bit>
#include <cmath>
#include <cstdint>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include "components/action.hpp"
#include "components/actuation.hpp"
#include "components/episode.hpp"
#include "components/metrics.hpp"
#include "components/observation.hpp"
#include "components/odometry.hpp"
#include "components/pose.hpp"
#include "engine/error.hpp"
#include "tests/support/test_support.hpp"
#include "tests/systems/action_test_scenes.hpp"

namespace cow {
namespace {

constexpr float kInf = kInfiniteDistance;

// ---- Success -------------------------------------------------------------------------------

TEST(MetricsSuccess, CowNeedsStopDistanceAndVisibility) {
  EXPECT_TRUE(cowSuccess(true, 0.99f, true));
  EXPECT_FALSE(cowSuccess(true, 1.01f, true));
  EXPECT_FALSE(cowSuccess(true, 0.99f, false));  // close enough, but not in view
  EXPECT_FALSE(cowSuccess(false, 0.5f, true));   // never called STOP
  EXPECT_TRUE(cowSuccess(true, 1.0f, true));     // "within 1.0 m" includes 1.0
  EXPECT_FALSE(cowSuccess(true, kInf, true));
  EXPECT_FALSE(cowSuccess(true, std::nanf(""), true));
  EXPECT_TRUE(cowSuccess(true, 1.4f, true, 1.5f));  // the threshold is a parameter
}

TEST(MetricsSuccess, HabitatNeedsStopNearAViewPoint) {
  EXPECT_TRUE(habitatSuccess(true, 0.09f));
  EXPECT_FALSE(habitatSuccess(true, 0.11f));
  EXPECT_FALSE(habitatSuccess(false, 0.0f));
  EXPECT_FALSE(habitatSuccess(true, 0.1f));  // habitat-lab: distance < success_distance
  EXPECT_FALSE(habitatSuccess(true, kInf));
  EXPECT_TRUE(habitatSuccess(true, 0.15f, 0.2f));
}

TEST(MetricsSuccess, HeadlineFollowsThePreset) {
  EXPECT_EQ(presetConfig("robothor-like").headline_success, SuccessDefinition::kCow);
  EXPECT_EQ(presetConfig("challenge-2021").headline_success, SuccessDefinition::kCow);
  EXPECT_EQ(presetConfig("habitat-like").headline_success, SuccessDefinition::kHabitat);
  EXPECT_EQ(toString(SuccessDefinition::kCow), "cow");
  EXPECT_EQ(toString(SuccessDefinition::kHabitat), "habitat");
}

// ---- SPL and SoftSPL -----------------------------------------------------------------------

TEST(MetricsSpl, HandComputedCases) {
  EXPECT_FLOAT_EQ(spl(true, 4.0f, 4.0f), 1.0f);  // p = l
  EXPECT_FLOAT_EQ(spl(true, 4.0f, 8.0f), 0.5f);  // p = 2l
  EXPECT_FLOAT_EQ(spl(true, 3.0f, 12.0f), 0.25f);
  EXPECT_EQ(spl(false, 4.0f, 4.0f), 0.0f);  // failure
  // p a hair below l (float rounding of the walked steps): capped at exactly 1.
  const float l = 5.0f;
  const float p = std::nextafter(l, 0.0f);
  ASSERT_LT(p, l);
  EXPECT_EQ(spl(true, l, p), 1.0f);
  EXPECT_EQ(spl(true, 2.0f, 0.5f), 1.0f);
}

TEST(MetricsSpl, DegenerateStartDistances) {
  EXPECT_EQ(spl(true, 0.0f, 0.0f), 1.0f);  // started on a view point and stayed
  EXPECT_EQ(spl(true, 0.0f, 1.0f), 0.0f);  // l / max(l, p) = 0 / 1
  EXPECT_EQ(spl(true, kInf, 3.0f), 0.0f);  // unreachable
  EXPECT_EQ(pathEfficiency(kInf, 0.0f), 0.0f);
  EXPECT_EQ(pathEfficiency(2.0f, std::nanf("")), 1.0f);
}

TEST(MetricsSoftSpl, HandComputedCases) {
  // d_0 = l = 4, d_T = 1: progress 0.75.
  EXPECT_FLOAT_EQ(softSpl(1.0f, 4.0f, 4.0f), 0.75f);
  EXPECT_FLOAT_EQ(softSpl(1.0f, 4.0f, 8.0f), 0.375f);  // and half efficiency
  // Reached the goal but walked 5 m for a 4 m path.
  EXPECT_FLOAT_EQ(softSpl(0.0f, 4.0f, 5.0f), 0.8f);
  // Ended further than it started: progress clipped to 0, not negative.
  EXPECT_EQ(softSpl(6.0f, 4.0f, 3.0f), 0.0f);
  // p < l by rounding: efficiency capped at 1.
  EXPECT_FLOAT_EQ(softSpl(2.0f, 4.0f, 3.9999998f), 0.5f);
  // d_0 = 0: 1 if still on the goal, else 0 (no division by zero).
  EXPECT_EQ(softSpl(0.0f, 0.0f, 0.0f), 1.0f);
  EXPECT_EQ(softSpl(0.5f, 0.0f, 1.0f), 0.0f);
  EXPECT_EQ(softSpl(1.0f, kInf, 1.0f), 0.0f);
  EXPECT_EQ(softSpl(kInf, 4.0f, 1.0f), 0.0f);
}

// ---- evaluateEpisode -----------------------------------------------------------------------

EpisodeMeasurements stoppedAtGoal() {
  EpisodeMeasurements m;
  m.index = 7;
  m.episode_id = "ep-7";
  m.scene = "house-3";
  m.category = "chair";
  m.stopped = true;
  m.steps = 20;
  m.moves = 19;
  m.moves_succeeded = 19;
  m.path_length_m = 6.0f;
  m.geodesic_start_m = 3.0f;
  m.geodesic_end_m = 0.05f;
  m.goal_distance_m = 0.8f;
  m.goal_visible = true;
  return m;
}

TEST(MetricsEvaluateEpisode, SuccessUnderBothDefinitions) {
  const EpisodeResult r = evaluateEpisode(stoppedAtGoal(), SuccessDefinition::kHabitat);
  EXPECT_EQ(r.index, 7);
  EXPECT_EQ(r.episode_id, "ep-7");
  EXPECT_EQ(r.scene, "house-3");
  EXPECT_EQ(r.category, "chair");
  EXPECT_TRUE(r.success_cow);
  EXPECT_TRUE(r.success_habitat);
  EXPECT_FLOAT_EQ(r.spl, 0.5f);  // 3 / max(3, 6)
  // (1 - 0.05 / 3) * 0.5
  EXPECT_NEAR(r.soft_spl, (1.0 - 0.05 / 3.0) * 0.5, 1e-6);
  EXPECT_FLOAT_EQ(r.distance_to_goal, 0.05f);
  EXPECT_EQ(r.steps, 20);
  EXPECT_FLOAT_EQ(r.path_length, 6.0f);
  EXPECT_FLOAT_EQ(r.geodesic_start, 3.0f);
  EXPECT_FLOAT_EQ(r.action_success_rate, 1.0f);
  EXPECT_TRUE(r.stopped);
  EXPECT_EQ(r.failure_reason, FailureReason::kNone);
}

TEST(MetricsEvaluateEpisode, SplUsesTheHeadlineSuccess) {
  EpisodeMeasurements m = stoppedAtGoal();
  m.geodesic_end_m = 0.3f;  // within 1 m of the object, not on a view point
  const EpisodeResult cow = evaluateEpisode(m, SuccessDefinition::kCow);
  const EpisodeResult habitat = evaluateEpisode(m, SuccessDefinition::kHabitat);
  EXPECT_TRUE(cow.success_cow);
  EXPECT_FALSE(cow.success_habitat);
  EXPECT_FLOAT_EQ(cow.spl, 0.5f);
  EXPECT_EQ(cow.failure_reason, FailureReason::kNone);
  EXPECT_EQ(habitat.spl, 0.0f);
  EXPECT_EQ(habitat.failure_reason, FailureReason::kStoppedFar);
  // SoftSPL needs no success: the same under either headline.
  EXPECT_EQ(cow.soft_spl, habitat.soft_spl);
  EXPECT_NEAR(cow.soft_spl, 0.9 * 0.5, 1e-6);
}

TEST(MetricsEvaluateEpisode, FailureReasons) {
  EpisodeMeasurements far = stoppedAtGoal();
  far.goal_distance_m = 1.01f;
  EXPECT_EQ(evaluateEpisode(far, SuccessDefinition::kCow).failure_reason,
            FailureReason::kStoppedFar);

  EpisodeMeasurements hidden = stoppedAtGoal();
  hidden.goal_visible = false;
  const EpisodeResult h = evaluateEpisode(hidden, SuccessDefinition::kCow);
  EXPECT_FALSE(h.success_cow);
  EXPECT_TRUE(h.success_habitat);  // habitat does not ask for visibility
  EXPECT_EQ(h.spl, 0.0f);
  EXPECT_EQ(h.failure_reason, FailureReason::kStoppedNotVisible);

  EpisodeMeasurements timeout = stoppedAtGoal();
  timeout.stopped = false;  // at the goal, but ran out of steps
  for (SuccessDefinition d : {SuccessDefinition::kCow, SuccessDefinition::kHabitat}) {
    const EpisodeResult t = evaluateEpisode(timeout, d);
    EXPECT_FALSE(t.success_cow);
    EXPECT_FALSE(t.success_habitat);
    EXPECT_EQ(t.spl, 0.0f);
    EXPECT_GT(t.soft_spl, 0.0f);
    EXPECT_FALSE(t.stopped);
    EXPECT_EQ(t.failure_reason, FailureReason::kStepLimit);
  }
}

TEST(MetricsEvaluateEpisode, UnreachableIsRecordedAsFailed) {
  EpisodeMeasurements m = stoppedAtGoal();
  m.geodesic_start_m = kInf;
  m.geodesic_end_m = kInf;
  const EpisodeResult r = evaluateEpisode(m, SuccessDefinition::kCow);
  EXPECT_FALSE(r.success_cow);
  EXPECT_FALSE(r.success_habitat);
  EXPECT_EQ(r.spl, 0.0f);
  EXPECT_EQ(r.soft_spl, 0.0f);
  EXPECT_TRUE(r.unreachable());
  EXPECT_EQ(toString(r.failure_reason), "unreachable");
  EXPECT_TRUE(std::isinf(r.geodesic_start));

  m.geodesic_start_m = std::nanf("");  // a failed query counts as no path
  EXPECT_TRUE(evaluateEpisode(m, SuccessDefinition::kHabitat).unreachable());
}

TEST(MetricsEvaluateEpisode, ActionSuccessRate) {
  EpisodeMeasurements m = stoppedAtGoal();
  m.moves = 8;
  m.moves_succeeded = 6;
  EXPECT_FLOAT_EQ(evaluateEpisode(m, SuccessDefinition::kCow).action_success_rate, 0.75f);
  m.moves = 0;  // STOP at once: no action failed
  m.moves_succeeded = 0;
  EXPECT_EQ(evaluateEpisode(m, SuccessDefinition::kCow).action_success_rate, 1.0f);
}

// ---- The accumulation system ---------------------------------------------------------------

class MetricsSystemTest : public ::testing::Test {
 protected:
  static constexpr int32_t kSlots = 3;
  MetricsSystemTest() : table(kSlots) {
    table.add(kActive);
    table.add(kTruePose);
    table.add(kAction);
    table.add(kActionSuccess);
    addMetricsColumns(table);
  }
  void act(int32_t slot, Action a, bool success, Vec3f move = {}) {
    table.get(kAction)[slot] = static_cast<int32_t>(a);
    table.get(kActionSuccess)[slot] = success ? 1 : 0;
    table.get(kTruePose)[slot].position = table.get(kTruePose)[slot].position + move;
  }
  Table table;
};

TEST_F(MetricsSystemTest, AccumulatesAnEpisodeUntilStop) {
  table.get(kActive)[0] = 1;
  table.get(kTruePose)[0].position = {1, 0, 2};
  resetEpisodeMetrics(table, 0, 1.0f);
  // Four 0.25 m steps along -Z, one turn, one blocked step, then STOP.
  for (int i = 0; i < 4; ++i) {
    act(0, Action::kMoveForward, true, {0, 0, -0.25f});
    EXPECT_EQ(metricsSystem(500, table), 1);
  }
  act(0, Action::kTurnLeft, true);
  metricsSystem(500, table);
  act(0, Action::kMoveForward, false);
  metricsSystem(500, table);
  EXPECT_EQ(table.get(kMetricEpisodeEnd)[0], static_cast<int32_t>(EpisodeEnd::kRunning));
  act(0, Action::kStop, false);
  metricsSystem(500, table);
  EXPECT_EQ(table.get(kMetricEpisodeEnd)[0], static_cast<int32_t>(EpisodeEnd::kStopped));

  EpisodeMeasurements m = measurementsFromSlot(table, 0);
  EXPECT_TRUE(m.stopped);
  EXPECT_EQ(m.steps, 7);  // STOP is a step
  EXPECT_EQ(m.moves, 6);  // STOP is not an action that can fail
  EXPECT_EQ(m.moves_succeeded, 5);
  EXPECT_FLOAT_EQ(m.path_length_m, 1.0f);
  EXPECT_EQ(m.geodesic_start_m, 1.0f);

  // A finished slot waiting for its refill is left alone.
  act(0, Action::kMoveForward, true, {0, 0, -0.25f});
  EXPECT_EQ(metricsSystem(500, table), 0);
  EXPECT_EQ(table.get(kMetricSteps)[0], 7);

  // The caller's end-of-episode queries: 0.05 m from a view point, the chair 0.7 m away, seen.
  m.index = 1;
  m.geodesic_end_m = 0.05f;
  m.goal_distance_m = 0.7f;
  m.goal_visible = true;
  const EpisodeResult r = evaluateEpisode(m, SuccessDefinition::kHabitat);
  EXPECT_TRUE(r.success_habitat);
  EXPECT_FLOAT_EQ(r.spl, 1.0f);  // walked exactly the 1 m geodesic
  EXPECT_NEAR(r.action_success_rate, 5.0 / 6.0, 1e-6);

  // The next episode in the slot starts from zero, at the slot's new start pose.
  table.get(kTruePose)[0].position = {5, 0, 5};
  resetEpisodeMetrics(table, 0, 2.0f);
  act(0, Action::kMoveForward, true, {0.25f, 0, 0});
  metricsSystem(500, table);
  m = measurementsFromSlot(table, 0);
  EXPECT_FALSE(m.stopped);
  EXPECT_EQ(m.steps, 1);
  EXPECT_FLOAT_EQ(m.path_length_m, 0.25f);
  EXPECT_EQ(m.geodesic_start_m, 2.0f);
}

// The estimate the agent acted from against the truth of that instant: an estimate that falls
// 0.1 m further behind along X with each step (the truth walks, the belief stays), so the
// errors at the three decision instants are 0, 0.1 and 0.2 m: ATE = sqrt(0.05 / 3).
TEST_F(MetricsSystemTest, TrajectoryErrorOfTheEstimateActedFrom) {
  table.add(kEstimatedPose);
  table.get(kActive)[0] = 1;
  table.get(kTruePose)[0].position = {1, 0.5f, 2};
  table.get(kEstimatedPose)[0].position = {1, 0, 2};  // height is not counted
  resetEpisodeMetrics(table, 0, 1.0f);
  for (int i = 0; i < 3; ++i) {
    act(0, Action::kMoveForward, true, {0.1f, 0, 0});
    metricsSystem(500, table);
  }
  const EpisodeMeasurements m = measurementsFromSlot(table, 0);
  EXPECT_NEAR(m.pose_error_squared_m2, 0.05f, 1e-6f);
  EXPECT_NEAR(evaluateEpisode(m, SuccessDefinition::kCow).ate, std::sqrt(0.05 / 3), 1e-6);
  // Reset for the next episode: no error carried over; none at all while the estimate holds.
  resetEpisodeMetrics(table, 0, 1.0f);
  table.get(kEstimatedPose)[0].position = table.get(kTruePose)[0].position;
  act(0, Action::kTurnLeft, true);
  metricsSystem(500, table);
  EXPECT_EQ(measurementsFromSlot(table, 0).pose_error_squared_m2, 0.0f);
  EXPECT_EQ(evaluateEpisode(measurementsFromSlot(table, 0), SuccessDefinition::kCow).ate, 0.0f);
}

TEST_F(MetricsSystemTest, StepLimitAndInactiveSlots) {
  table.get(kActive)[1] = 0;  // free slot
  table.get(kActive)[2] = 1;
  resetEpisodeMetrics(table, 2, 3.0f);
  for (int i = 0; i < 3; ++i) {
    act(1, Action::kMoveForward, true, {1, 0, 0});
    act(2, Action::kTurnRight, true);
    EXPECT_EQ(metricsSystem(3, table), 1);
  }
  EXPECT_EQ(table.get(kMetricEpisodeEnd)[2], static_cast<int32_t>(EpisodeEnd::kStepLimit));
  EXPECT_EQ(table.get(kMetricSteps)[1], 0);
  EXPECT_EQ(table.get(kMetricPathLength)[1], 0.0f);
  const EpisodeMeasurements m = measurementsFromSlot(table, 2);
  EXPECT_FALSE(m.stopped);
  EXPECT_EQ(m.steps, 3);
  EXPECT_EQ(m.path_length_m, 0.0f);  // turning in place walks nowhere

  // STOP on the last allowed step is a STOP, not a timeout.
  resetEpisodeMetrics(table, 2, 3.0f);
  act(2, Action::kMoveForward, true, {0, 0, 0.25f});
  metricsSystem(2, table);
  act(2, Action::kStop, false);
  metricsSystem(2, table);
  EXPECT_EQ(table.get(kMetricEpisodeEnd)[2], static_cast<int32_t>(EpisodeEnd::kStopped));
}

// Where an episode ended, against its goals: distance to the goal's footprint, geodesic distance
// to its view points around a divider, and whether it is in the last frame.
TEST(MetricsEpisodeEnd, MeasuresTheGoalFromTheFinalPose) {
  const Scene scene = testing::walledFloor(true);  // divider at x in [2.95, 3.05]
  const NavMesh navmesh = NavMesh::build(scene);
  // Instance 1 is the floor: as a goal its footprint holds the agent, distance 0.
  const int32_t floor_id = 1;
  Table table(1);
  table.add(kTruePose);
  table.add(kInstance, {2, 2});
  table.get(kTruePose)[0] = Pose{{1.0f, 0.0f, 2.0f}, 0.0f};
  ObjectGoal goal;
  goal.object_id = floor_id;
  goal.view_points = {{1.0f, 0.0f, 3.0f}};
  ObjectGoal unknown;
  unknown.object_id = 999;  // not an instance of the scene: ignored for the distance
  const std::vector<ObjectGoal> goals = {goal, unknown};
  EpisodeMeasurements m;
  measureEpisodeEnd(table, 0, scene, navmesh, goals, m);
  EXPECT_EQ(m.goal_distance_m, 0.0f);
  EXPECT_NEAR(m.geodesic_end_m, 1.0f, 0.05f);
  EXPECT_FALSE(m.goal_visible);
  table.slot(kInstance, 0)[3] = floor_id;
  measureEpisodeEnd(table, 0, scene, navmesh, goals, m);
  EXPECT_TRUE(m.goal_visible);
  // A view point on the other side of the divider: no path there (the divider spans the floor).
  goal.view_points = {{5.0f, 0.0f, 2.0f}};
  measureEpisodeEnd(table, 0, scene, navmesh, std::vector<ObjectGoal>{goal}, m);
  EXPECT_FALSE(std::isfinite(m.geodesic_end_m));
  // No goals at all: nothing is near, nothing is reachable.
  measureEpisodeEnd(table, 0, scene, navmesh, {}, m);
  EXPECT_FALSE(std::isfinite(m.goal_distance_m));
  EXPECT_FALSE(std::isfinite(m.geodesic_end_m));
}

// A new episode's first tick executes nothing (kNoAction): no step is counted.
TEST_F(MetricsSystemTest, NoActionYetIsNotAStep) {
  table.get(kActive)[0] = 1;
  resetEpisodeMetrics(table, 0, 3.0f);
  table.get(kAction)[0] = kNoAction;
  EXPECT_EQ(metricsSystem(1, table), 0);
  EXPECT_EQ(table.get(kMetricSteps)[0], 0);
  EXPECT_EQ(table.get(kMetricEpisodeEnd)[0], static_cast<int32_t>(EpisodeEnd::kRunning));
  act(0, Action::kTurnLeft, true);
  EXPECT_EQ(metricsSystem(1, table), 1);
  EXPECT_EQ(table.get(kMetricEpisodeEnd)[0], static_cast<int32_t>(EpisodeEnd::kStepLimit));
}

TEST_F(MetricsSystemTest, NewColumnsStartUnreachableAndRunning) {
  for (int32_t s = 0; s < kSlots; ++s) {
    EXPECT_TRUE(std::isinf(table.get(kMetricStartGeodesic)[s]));
    EXPECT_EQ(table.get(kMetricEpisodeEnd)[s], static_cast<int32_t>(EpisodeEnd::kRunning));
  }
}

}  // namespace
}  // namespace cow
