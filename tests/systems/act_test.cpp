#include "systems/act.hpp"

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <cmath>
#include <cstring>
#include <vector>

#include "components/action.hpp"
#include "components/actuation.hpp"
#include "components/episode.hpp"
#include "components/pose.hpp"
#include "tests/systems/action_test_scenes.hpp"

namespace cow {
namespace {

using testing::dividedMesh;
using testing::openMesh;

// A table of `capacity` slots, every one active, in scene 0 of `mesh`.
struct World {
  Table table;
  std::vector<const NavMesh*> meshes;
  ActScratch scratch;
  Config config;

  World(int32_t capacity, const NavMesh& mesh)
      : table(capacity), meshes{&mesh}, scratch(meshes), config(presetConfig("habitat-like")) {
    addActColumns(table);
    for (int32_t& a : table.add(kActive)) a = 1;
    table.add(kSceneIndex);
  }
  Pose& pose(int32_t s) { return table.slot(kTruePose, s)[0]; }
  void act(int32_t s, Action a) { table.slot(kAction, s)[0] = static_cast<int32_t>(a); }
  int32_t success(int32_t s) { return table.slot(kActionSuccess, s)[0]; }
  int32_t collided(int32_t s) { return table.slot(kCollided, s)[0]; }
  void step() { actSystem(config, meshes, scratch, table); }
};

float planar(Vec3f a, Vec3f b) { return std::hypot(a.x - b.x, a.z - b.z); }

TEST(WrapYaw, KeepsHalfOpenRange) {
  EXPECT_FLOAT_EQ(wrapYaw(0.5f), 0.5f);
  EXPECT_FLOAT_EQ(wrapYaw(kPi), kPi);
  EXPECT_FLOAT_EQ(wrapYaw(-kPi), kPi);
  EXPECT_NEAR(wrapYaw(3 * kPi), kPi, 1e-5f);
  EXPECT_NEAR(wrapYaw(-3.5f), -3.5f + 2 * kPi, 1e-6f);
  EXPECT_NEAR(wrapYaw(7.0f), 7.0f - 2 * kPi, 1e-6f);
  for (float y = -20.0f; y < 20.0f; y += 0.37f) {
    const float w = wrapYaw(y);
    EXPECT_GT(w, -kPi);
    EXPECT_LE(w, kPi);
    EXPECT_NEAR(std::cos(w), std::cos(y), 1e-5f);
    EXPECT_NEAR(std::sin(w), std::sin(y), 1e-5f);
  }
}

TEST(Act, ForwardInOpenSpaceMovesExactlyForwardM) {
  World w(4, openMesh());
  const float yaws[4] = {0.0f, kPi / 2, 1.0f, -2.5f};
  for (int32_t s = 0; s < 4; ++s) {
    w.pose(s) = Pose{{3.0f, 0.0f, 2.0f}, yaws[s]};
    w.act(s, Action::kMoveForward);
  }
  w.step();
  for (int32_t s = 0; s < 4; ++s) {
    const Pose p = w.pose(s);
    // forwardOf(yaw) = (-sin yaw, 0, -cos yaw): yaw 0 walks toward -z, pi/2 toward -x.
    EXPECT_NEAR(p.position.x, 3.0f - 0.25f * std::sin(yaws[s]), 1e-5f) << s;
    EXPECT_NEAR(p.position.z, 2.0f - 0.25f * std::cos(yaws[s]), 1e-5f) << s;
    EXPECT_NEAR(p.position.y, 0.0f, 0.06f) << s;  // on the floor, within a voxel of it
    EXPECT_NEAR(planar(p.position, {3.0f, 0.0f, 2.0f}), 0.25f, 1e-5f) << s;
    EXPECT_EQ(p.yaw, yaws[s]);
    EXPECT_EQ(w.success(s), 1);
    EXPECT_EQ(w.collided(s), 0);
    EXPECT_EQ(w.table.slot(kExecutedAction, s)[0], static_cast<int32_t>(Action::kMoveForward));
  }
  // The configured step length, not a built-in one.
  w.config.actions.forward_m = 0.1f;
  w.pose(0) = Pose{{3.0f, 0.0f, 2.0f}, 0.0f};
  w.step();
  EXPECT_NEAR(w.pose(0).position.z, 1.9f, 1e-5f);
}

TEST(Act, TurnsAddExactlyTurnDeg) {
  World w(2, openMesh());
  const Vec3f start{3.0f, 0.0f, 2.0f};
  w.pose(0) = Pose{start, 0.0f};
  w.pose(1) = Pose{start, 0.0f};
  w.act(0, Action::kTurnLeft);
  w.act(1, Action::kTurnRight);
  w.step();
  EXPECT_NEAR(w.pose(0).yaw, kPi / 6, 1e-6f);
  EXPECT_NEAR(w.pose(1).yaw, -kPi / 6, 1e-6f);
  for (int32_t s = 0; s < 2; ++s) {
    EXPECT_EQ(w.pose(s).position.x, start.x);
    EXPECT_EQ(w.pose(s).position.z, start.z);
    EXPECT_EQ(w.success(s), 1);
    EXPECT_EQ(w.collided(s), 0);
  }
  // Five more turns each; the next one crosses +-pi to -150 / +150 degrees.
  for (int i = 0; i < 5; ++i) w.step();
  // 180 degrees either way; the summed float turns land within rounding of +-pi.
  EXPECT_NEAR(wrapYaw(w.pose(0).yaw - kPi), 0.0f, 1e-5f);
  EXPECT_NEAR(wrapYaw(w.pose(1).yaw - kPi), 0.0f, 1e-5f);
  w.step();
  EXPECT_NEAR(w.pose(0).yaw, -5 * kPi / 6, 1e-5f);
  EXPECT_NEAR(w.pose(1).yaw, 5 * kPi / 6, 1e-5f);
  // Twelve turns in all: back to the start heading.
  for (int i = 0; i < 5; ++i) w.step();
  EXPECT_NEAR(w.pose(0).yaw, 0.0f, 1e-5f);
  EXPECT_NEAR(w.pose(1).yaw, 0.0f, 1e-5f);
}

TEST(Act, StopAndInactiveChangeNothing) {
  World w(2, openMesh());
  w.config.actuation_noise = ActuationNoise::kRobothor;
  resetActuationStream(w.table, 0, 1, 11);
  resetActuationStream(w.table, 1, 1, 12);
  const Pose start{{2.0f, 0.0f, 1.5f}, 0.7f};
  w.pose(0) = start;
  w.pose(1) = start;
  w.act(0, Action::kStop);
  w.act(1, Action::kMoveForward);
  w.table.slot(kActive, 1)[0] = 0;
  const Rng rng0 = w.table.slot(kActuationRng, 0)[0];
  const Rng rng1 = w.table.slot(kActuationRng, 1)[0];
  w.step();
  for (int32_t s = 0; s < 2; ++s) {
    EXPECT_EQ(std::memcmp(&w.pose(s), &start, sizeof(Pose)), 0) << s;
    EXPECT_EQ(w.success(s), 0);
    EXPECT_EQ(w.collided(s), 0);
  }
  // STOP draws no noise; an inactive slot is not touched at all.
  EXPECT_EQ(w.table.slot(kActuationRng, 0)[0].state(), rng0.state());
  EXPECT_EQ(w.table.slot(kActuationRng, 1)[0].state(), rng1.state());
  EXPECT_EQ(w.table.slot(kExecutedAction, 0)[0], static_cast<int32_t>(Action::kStop));
  EXPECT_EQ(w.table.slot(kExecutedAction, 1)[0], kNoAction);
}

// A new episode's first tick: no action chosen yet, so nothing moves and no noise is drawn.
TEST(Act, NoActionYetLeavesTheSlotAlone) {
  World w(1, openMesh());
  w.config.actuation_noise = ActuationNoise::kRobothor;
  resetActuationStream(w.table, 0, 1, 11);
  const Pose start{{2.0f, 0.0f, 1.5f}, 0.7f};
  w.pose(0) = start;
  w.table.slot(kAction, 0)[0] = kNoAction;
  const Rng rng = w.table.slot(kActuationRng, 0)[0];
  w.step();
  EXPECT_EQ(std::memcmp(&w.pose(0), &start, sizeof(Pose)), 0);
  EXPECT_EQ(w.table.slot(kActuationRng, 0)[0].state(), rng.state());
  EXPECT_EQ(w.table.slot(kExecutedAction, 0)[0], kNoAction);
  EXPECT_EQ(w.success(0), 0);
}

// The divider's near face is at x = 2.95; the navmesh keeps erosionRadius() (+ up to a cell)
// clear of it, so its edge lies in [2.95 - e - cell, 2.95 - e].
struct Edge {
  float lo, hi;
};
Edge dividerEdge() {
  const NavMesh& mesh = dividedMesh();
  const float e = mesh.erosionRadius();
  return {2.95f - e - mesh.params().cell_size - 1e-3f, 2.95f - e + 1e-3f};
}

TEST(Act, SlideAlongWallAtAnAngle) {
  const Edge edge = dividerEdge();
  World w(1, dividedMesh());
  w.config.collision = CollisionMode::kSlide;
  // Heading 45 degrees between +x and -z: forwardOf(-pi/4) = (0.707, 0, -0.707).
  const Pose start{{edge.lo - 0.1f, 0.0f, 2.0f}, -kPi / 4};
  w.pose(0) = start;
  w.act(0, Action::kMoveForward);
  w.step();
  const Pose p = w.pose(0);
  const float step = 0.25f / std::sqrt(2.0f);
  EXPECT_EQ(w.collided(0), 1);
  EXPECT_EQ(w.success(0), 1);
  // Stopped at the wall's clearance in x, but kept sliding along it in z.
  EXPECT_GE(p.position.x, edge.lo);
  EXPECT_LE(p.position.x, edge.hi);
  EXPECT_LT(p.position.x, start.position.x + step - 0.01f);
  EXPECT_NEAR(p.position.z, start.position.z - step, 0.01f);
  EXPECT_EQ(p.yaw, start.yaw);
}

TEST(Act, FailModeStaysPutOnCollision) {
  const Edge edge = dividerEdge();
  World w(1, dividedMesh());
  w.config.collision = CollisionMode::kFail;
  w.config.actuation_noise = ActuationNoise::kRobothor;  // a blocked move does not drift either
  resetActuationStream(w.table, 0, 3, 4);
  const Pose start{{edge.lo - 0.1f, 0.0f, 2.0f}, -kPi / 4};
  w.pose(0) = start;
  w.act(0, Action::kMoveForward);
  w.step();
  EXPECT_EQ(std::memcmp(&w.pose(0), &start, sizeof(Pose)), 0);
  EXPECT_EQ(w.collided(0), 1);
  EXPECT_EQ(w.success(0), 0);
  // Away from the wall the same mode moves normally.
  w.pose(0) = Pose{{1.5f, 0.0f, 2.0f}, kPi / 2};
  w.step();
  EXPECT_EQ(w.collided(0), 0);
  EXPECT_EQ(w.success(0), 1);
  EXPECT_NEAR(w.pose(0).position.x, 1.25f, 0.03f);  // 0.25 m toward -x, give or take the noise
}

TEST(Act, HeadOnIntoWallStopsAtIt) {
  const Edge edge = dividerEdge();
  World w(1, dividedMesh());
  w.config.collision = CollisionMode::kSlide;
  const Pose start{{edge.lo - 0.05f, 0.0f, 2.0f}, -kPi / 2};  // facing +x
  w.pose(0) = start;
  w.act(0, Action::kMoveForward);
  w.step();
  EXPECT_EQ(w.collided(0), 1);
  EXPECT_EQ(w.success(0), 1);  // it did cover the last few centimetres
  const Pose at_wall = w.pose(0);
  EXPECT_GE(at_wall.position.x, edge.lo);
  EXPECT_LE(at_wall.position.x, edge.hi);
  EXPECT_NEAR(at_wall.position.z, 2.0f, 1e-3f);
  w.step();
  EXPECT_EQ(w.collided(0), 1);
  EXPECT_EQ(w.success(0), 0);
  EXPECT_NEAR(w.pose(0).position.x, at_wall.position.x, 1e-3f);
}

// Running mean and population standard deviation.
struct Moments {
  double sum = 0, sum_sq = 0;
  int64_t n = 0;
  void add(double v) {
    sum += v;
    sum_sq += v * v;
    ++n;
  }
  double mean() const { return sum / static_cast<double>(n); }
  double std() const { return std::sqrt(sum_sq / static_cast<double>(n) - mean() * mean()); }
};

// The preset's noise times `scale` (actuation_noise_scale): means and standard deviations.
void expectRobothorNoise(float scale) {
  constexpr int32_t kSlots = 64, kSteps = 64;  // 4096 samples of each
  World w(kSlots, openMesh());
  w.config.actuation_noise = ActuationNoise::kRobothor;
  w.config.actuation_noise_scale = scale;
  for (int32_t s = 0; s < kSlots; ++s) resetActuationStream(w.table, s, 2026, 1000 + s);
  const Pose start{{3.0f, 0.0f, 2.0f}, 0.4f};
  const double deg = kPi / 180.0;
  Moments forward, drift, turn;
  for (int32_t t = 0; t < kSteps; ++t) {
    // Every step from the same spot, so the open floor never runs out.
    for (int32_t s = 0; s < kSlots; ++s) {
      w.pose(s) = start;
      w.act(s, Action::kMoveForward);
    }
    w.step();
    for (int32_t s = 0; s < kSlots; ++s) {
      ASSERT_EQ(w.collided(s), 0);
      forward.add(planar(w.pose(s).position, start.position) - 0.25);
      drift.add(w.pose(s).yaw - start.yaw);
    }
    for (int32_t s = 0; s < kSlots; ++s) {
      w.pose(s) = start;
      w.act(s, Action::kTurnLeft);
    }
    w.step();
    for (int32_t s = 0; s < kSlots; ++s) turn.add(w.pose(s).yaw - start.yaw - 30 * deg);
  }
  // Means within 4 standard errors (sigma / sqrt(4096) = sigma / 64), stds within 6 %
  // (the standard error of a std is sigma / sqrt(2n), 1.1 %).
  const double k = scale;
  EXPECT_NEAR(forward.mean(), 0.001 * k, 4 * 0.005 * k / 64);
  EXPECT_NEAR(forward.std(), 0.005 * k, 0.06 * 0.005 * k);
  EXPECT_NEAR(drift.mean(), 0.0, 4 * 0.25 * deg * k / 64);
  EXPECT_NEAR(drift.std(), 0.25 * deg * k, 0.06 * 0.25 * deg * k);
  EXPECT_NEAR(turn.mean(), 0.0, 4 * 0.5 * deg * k / 64);
  EXPECT_NEAR(turn.std(), 0.5 * deg * k, 0.06 * 0.5 * deg * k);
}

TEST(Act, RobothorNoiseMatchesPreset) { expectRobothorNoise(1.0f); }

// Twice the preset's noise, the "2x stronger" setting drift correction is measured under.
TEST(Act, NoiseScaleMultipliesMeansAndDeviations) { expectRobothorNoise(2.0f); }

// A fixed, varied action sequence (mostly forward, so it bumps into the divider and walls).
Action scriptedAction(int32_t t) {
  const int32_t k = t % 11;
  if (k == 3 || k == 7) return Action::kTurnLeft;
  if (k == 9) return Action::kTurnRight;
  return Action::kMoveForward;
}

// The true poses of episode `episode` run in `slot` of a batch of `capacity` on `threads`
// threads, the other slots running other episodes with other actions.
std::vector<Pose> noisyTrajectory(int32_t capacity, int32_t slot, int threads, int64_t episode) {
  tbb::global_control limit(tbb::global_control::max_allowed_parallelism,
                            static_cast<size_t>(threads));
  constexpr int32_t kSteps = 200;
  World w(capacity, dividedMesh());
  w.config.actuation_noise = ActuationNoise::kRobothor;
  w.config.collision = CollisionMode::kSlide;
  for (int32_t s = 0; s < capacity; ++s) {
    resetActuationStream(w.table, s, 99, s == slot ? episode : 500 + s);
    w.pose(s) = Pose{{1.0f + 0.1f * static_cast<float>(s % 4), 0.0f, 2.0f}, -kPi / 2};
  }
  w.pose(slot) = Pose{{1.5f, 0.0f, 2.0f}, -kPi / 3};
  std::vector<Pose> trajectory;
  int32_t collisions = 0;
  for (int32_t t = 0; t < kSteps; ++t) {
    for (int32_t s = 0; s < capacity; ++s) w.act(s, scriptedAction(t + 3 * s));
    w.act(slot, scriptedAction(t));
    w.step();
    trajectory.push_back(w.pose(slot));
    collisions += w.collided(slot);
  }
  EXPECT_GT(collisions, 0);  // the run does exercise the wall-sliding path
  return trajectory;
}

TEST(Act, NoisyTrajectoryIndependentOfSlotBatchAndThreads) {
  const std::vector<Pose> alone = noisyTrajectory(1, 0, 1, 42);
  const std::vector<Pose> batched = noisyTrajectory(8, 5, 2, 42);
  const std::vector<Pose> large = noisyTrajectory(64, 37, 2, 42);
  ASSERT_EQ(alone.size(), batched.size());
  EXPECT_EQ(std::memcmp(alone.data(), batched.data(), alone.size() * sizeof(Pose)), 0);
  EXPECT_EQ(std::memcmp(alone.data(), large.data(), alone.size() * sizeof(Pose)), 0);
  // And the noise is there: another episode id walks a different path.
  const std::vector<Pose> other = noisyTrajectory(1, 0, 1, 43);
  EXPECT_NE(std::memcmp(alone.data(), other.data(), alone.size() * sizeof(Pose)), 0);
}

}  // namespace
}  // namespace cow
