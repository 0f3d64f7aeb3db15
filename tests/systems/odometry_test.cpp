#include "systems/odometry.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <vector>

#include "components/action.hpp"
#include "components/actuation.hpp"
#include "components/episode.hpp"
#include "components/odometry.hpp"
#include "systems/act.hpp"
#include "tests/systems/action_test_scenes.hpp"

namespace cow {
namespace {

struct Odometer {
  Table table;
  Config config = presetConfig("habitat-like");

  explicit Odometer(int32_t capacity) : table(capacity) {
    for (int32_t& a : table.add(kActive)) a = 1;
    addOdometryColumns(table);
  }
  Pose& estimate(int32_t s) { return table.slot(kEstimatedPose, s)[0]; }
  // One tick having executed `a` (and failure_check's verdict on it).
  void step(int32_t s, Action a, bool failed = false) {
    table.slot(kExecutedAction, s)[0] = static_cast<int32_t>(a);
    table.slot(kActionFailed, s)[0] = failed ? 1 : 0;
    odometrySystem(config, table);
  }
};

// Four sides of four steps, each followed by three left turns: a closed 1 m square.
std::vector<Action> squarePath() {
  std::vector<Action> path;
  for (int side = 0; side < 4; ++side) {
    for (int i = 0; i < 4; ++i) path.push_back(Action::kMoveForward);
    for (int i = 0; i < 3; ++i) path.push_back(Action::kTurnLeft);
  }
  return path;
}

TEST(Odometry, SquarePathSumsTheIntendedDeltas) {
  Odometer o(1);
  const Pose start{{1.0f, 0.0f, 3.0f}, 0.3f};
  resetOdometry(o.table, 0, start);
  const std::vector<Action> path = squarePath();
  for (size_t i = 0; i < path.size(); ++i) {
    o.step(0, path[i]);
    if (i == 3) {  // one side: 1 m along the start heading
      EXPECT_NEAR(o.estimate(0).position.x, 1.0f - std::sin(0.3f), 1e-5f);
      EXPECT_NEAR(o.estimate(0).position.z, 3.0f - std::cos(0.3f), 1e-5f);
      EXPECT_EQ(o.estimate(0).yaw, 0.3f);
    }
    if (i == 6) {
      EXPECT_NEAR(o.estimate(0).yaw, 0.3f + kPi / 2, 1e-5f);
    }
    if (i == 10) {  // the far corner: the diagonal of the square, 45 degrees off the heading
      const float diagonal = 0.3f + kPi / 4;
      EXPECT_NEAR(o.estimate(0).position.x, 1.0f - std::sqrt(2.0f) * std::sin(diagonal), 1e-5f);
      EXPECT_NEAR(o.estimate(0).position.z, 3.0f - std::sqrt(2.0f) * std::cos(diagonal), 1e-5f);
    }
  }
  EXPECT_NEAR(o.estimate(0).position.x, start.position.x, 1e-5f);
  EXPECT_NEAR(o.estimate(0).position.z, start.position.z, 1e-5f);
  EXPECT_EQ(o.estimate(0).position.y, start.position.y);
  EXPECT_NEAR(wrapYaw(o.estimate(0).yaw - start.yaw), 0.0f, 1e-5f);
  // Uncorrected, the dead-reckoned pose is the estimate.
  EXPECT_EQ(std::memcmp(&o.table.slot(kDeadReckonedPose, 0)[0], &o.estimate(0), sizeof(Pose)), 0);
}

TEST(Odometry, FailedStopAndNoActionDoNotMoveTheEstimate) {
  Odometer o(1);
  const Pose start{{2.0f, 0.5f, -1.0f}, -1.2f};
  resetOdometry(o.table, 0, start);
  o.step(0, Action::kMoveForward, true);
  o.step(0, Action::kTurnLeft, true);
  o.step(0, Action::kStop);
  o.step(0, static_cast<Action>(kNoAction));
  EXPECT_EQ(std::memcmp(&o.estimate(0), &start, sizeof(Pose)), 0);
  o.step(0, Action::kTurnRight);
  EXPECT_NEAR(o.estimate(0).yaw, -1.2f - kPi / 6, 1e-6f);
  // The configured deltas, not built-in ones.
  o.config.actions.forward_m = 0.5f;
  o.config.actions.turn_deg = 90.0f;
  o.step(0, Action::kTurnLeft);
  EXPECT_NEAR(o.estimate(0).yaw, -1.2f - kPi / 6 + kPi / 2, 1e-6f);
  o.step(0, Action::kMoveForward);
  const float yaw = o.estimate(0).yaw;
  EXPECT_NEAR(o.estimate(0).position.x, 2.0f - 0.5f * std::sin(yaw), 1e-5f);
  EXPECT_NEAR(o.estimate(0).position.z, -1.0f - 0.5f * std::cos(yaw), 1e-5f);
}

// odometry=true-pose: the estimate is the true pose of every active slot, whatever was meant.
TEST(Odometry, TruePoseModeCopiesTheTruthOfActiveSlots) {
  Odometer o(2);
  o.table.add(kTruePose);
  o.config.odometry = OdometryMode::kTruePose;
  const Pose start{{2.0f, 0.0f, -1.0f}, 0.4f}, truth{{2.3f, 0.0f, -1.1f}, 0.45f};
  for (int32_t s = 0; s < 2; ++s) {
    resetOdometry(o.table, s, start);
    o.table.slot(kTruePose, s)[0] = truth;
  }
  o.table.slot(kActive, 1)[0] = 0;
  o.step(0, Action::kTurnLeft);
  EXPECT_EQ(std::memcmp(&o.estimate(0), &truth, sizeof(Pose)), 0);
  EXPECT_EQ(std::memcmp(&o.estimate(1), &start, sizeof(Pose)), 0) << "inactive: untouched";
  // What dead reckoning would believe is still integrated from the start, for the drift plots.
  const Pose& believed = o.table.slot(kDeadReckonedPose, 0)[0];
  EXPECT_NEAR(believed.yaw, start.yaw + kPi / 6, 1e-6f);
  EXPECT_EQ(believed.position.x, start.position.x);
}

TEST(Odometry, InactiveSlotsAndResetWrap) {
  Odometer o(2);
  resetOdometry(o.table, 0, Pose{{0, 0, 0}, 0});
  resetOdometry(o.table, 1, Pose{{0, 0, 0}, -kPi});  // written as +pi
  EXPECT_EQ(o.estimate(1).yaw, kPi);
  o.table.slot(kActive, 1)[0] = 0;
  o.table.slot(kExecutedAction, 1)[0] = static_cast<int32_t>(Action::kMoveForward);
  o.step(0, Action::kMoveForward);
  EXPECT_NEAR(o.estimate(0).position.z, -0.25f, 1e-6f);
  EXPECT_EQ(o.estimate(1).position.z, 0.0f);
}

// act then odometry, tick after tick, on the open floor: returns the final true and estimated
// poses after the square path from `start`.
struct SquareWalk {
  Pose truth, estimate;
};
SquareWalk walkSquare(ActuationNoise noise, const Pose& start) {
  static const NavMesh mesh = NavMesh::build(testing::walledFloor(false));
  const std::vector<const NavMesh*> meshes{&mesh};
  ActScratch scratch(meshes);
  Config config = presetConfig("habitat-like");
  config.actuation_noise = noise;
  Table table(1);
  addActColumns(table);
  addOdometryColumns(table);
  table.slot(kTruePose, 0)[0] = start;
  resetActuationStream(table, 0, 7, 123);
  resetOdometry(table, 0, start);
  for (Action a : squarePath()) {
    table.slot(kAction, 0)[0] = static_cast<int32_t>(a);
    actSystem(config, meshes, scratch, table);
    EXPECT_EQ(table.slot(kCollided, 0)[0], 0);
    odometrySystem(config, table);  // kActionFailed stays 0: nothing fails in open space
  }
  return {table.slot(kTruePose, 0)[0], table.slot(kEstimatedPose, 0)[0]};
}

float planar(Vec3f a, Vec3f b) { return std::hypot(a.x - b.x, a.z - b.z); }

TEST(Odometry, MatchesTruthWithoutNoiseAndDivergesWithIt) {
  const Pose start{{2.5f, 0.0f, 2.5f}, 0.0f};  // the square spans x in [1.5, 2.5], z in [1.5, 2.5]
  const SquareWalk exact = walkSquare(ActuationNoise::kNone, start);
  EXPECT_NEAR(planar(exact.truth.position, start.position), 0.0f, 1e-5f);
  EXPECT_NEAR(planar(exact.estimate.position, exact.truth.position), 0.0f, 1e-5f);
  EXPECT_NEAR(wrapYaw(exact.estimate.yaw - exact.truth.yaw), 0.0f, 1e-5f);

  const SquareWalk noisy = walkSquare(ActuationNoise::kRobothor, start);
  // The estimate only knows the intended actions: it closes the square exactly...
  EXPECT_NEAR(planar(noisy.estimate.position, start.position), 0.0f, 1e-5f);
  EXPECT_NEAR(wrapYaw(noisy.estimate.yaw - start.yaw), 0.0f, 1e-5f);
  // ...while the body, 28 noisy actions later, does not (yaw std about 2 degrees here).
  EXPECT_GT(planar(noisy.truth.position, noisy.estimate.position), 1e-3f);
  EXPECT_GT(std::abs(wrapYaw(noisy.truth.yaw - noisy.estimate.yaw)), 1e-3f);
  EXPECT_LT(planar(noisy.truth.position, noisy.estimate.position), 0.5f);
}

}  // namespace
}  // namespace cow
