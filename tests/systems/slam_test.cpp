#include "systems/slam.hpp"

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <cmath>
#include <cstdint>
#include <vector>

#include "components/action.hpp"
#include "components/episode.hpp"
#include "components/map.hpp"
#include "components/observation.hpp"
#include "components/odometry.hpp"
#include "systems/act.hpp"
#include "systems/mapping.hpp"
#include "systems/render.hpp"
#include "tests/support/synthetic_scene.hpp"

namespace cow {
namespace {

// A 6 m x 4 m room (x in [0, 6], z in [0, 4]) with pillars and a wall stub off the loop the
// tests drive, so that every view has structure to match.
Scene pillarRoom() {
  testing::SyntheticSceneBuilder b;
  b.floor(0, 0, 6, 4);
  b.wall(-0.1f, -0.1f, 6.1f, 0);
  b.wall(-0.1f, 4, 6.1f, 4.1f);
  b.wall(-0.1f, 0, 0, 4);
  b.wall(6, 0, 6.1f, 4);
  b.wall(2.5f, 3.3f, 2.6f, 4);
  for (const Vec3f at : {Vec3f{3, 0, 0.4f}, Vec3f{2, 0, 3.1f}, Vec3f{4.5f, 0, 3.2f},
                         Vec3f{0.4f, 0, 0.4f}, Vec3f{5.5f, 0, 0.5f}, Vec3f{3.5f, 0, 2.6f}})
    b.box("pillar", {at.x - 0.2f, 0, at.z - 0.2f}, {at.x + 0.2f, 1.0f, at.z + 0.2f});
  return b.build("pillar-room");
}

// A loop around the room's middle and half of it again: from (1, 1.8) facing +x, 4 m along x,
// 0.8 m along -z, back 4 m, 0.8 m along +z (each corner three left turns), then 2 m along +x
// over the start's ground.
std::vector<Action> loopActions() {
  std::vector<Action> a;
  const auto forward = [&](int n) {
    a.insert(a.end(), static_cast<size_t>(n), Action::kMoveForward);
  };
  const auto left = [&] { a.insert(a.end(), 3, Action::kTurnLeft); };
  forward(16);
  left();
  forward(3);
  left();
  forward(16);
  left();
  forward(3);
  left();
  forward(8);
  return a;
}
const Pose kStart{{1.0f, 0.0f, 1.8f}, -kPi / 2};  // facing +x

// `pose` after `action`, the forward step scaled by `stretch` and every turn off by `bias` rad.
Pose applied(Pose pose, Action action, float stretch = 1, float bias = 0) {
  switch (action) {
    case Action::kMoveForward:
      pose.position = pose.position + forwardOf(pose.yaw) * (0.25f * stretch);
      break;
    case Action::kTurnLeft:
      pose.yaw = wrapYaw(pose.yaw + kPi / 6 + bias);
      break;
    case Action::kTurnRight:
      pose.yaw = wrapYaw(pose.yaw - kPi / 6 + bias);
      break;
    default:
      break;
  }
  return pose;
}

struct Drift {
  float stretch = 1, bias = 0;
};

// Every slot drives loopActions() in the room: the truth with the slot's drift, the estimate by
// dead reckoning from the slam-corrected one; render, slam, mapping each step.
struct Drive {
  std::vector<std::vector<Pose>> truth, estimate, dead_reckoning;  // [slot][step]
  std::vector<std::vector<uint8_t>> maps;                          // [slot] final occupancy
  // [slot] occupancy of the keyframes fused again at their corrected and dead-reckoned poses
  std::vector<std::vector<uint8_t>> corrected_maps, uncorrected_maps;
  std::vector<SlamStats> stats;
};

Drive drive(const std::vector<Drift>& drifts, int32_t threads) {
  tbb::global_control limit(tbb::global_control::max_allowed_parallelism,
                            static_cast<size_t>(threads));
  static const RenderScene scene(pillarRoom());
  const auto capacity = static_cast<int32_t>(drifts.size());
  Camera camera;
  MappingConfig mapping;
  Table table(capacity);
  addRenderColumns(camera, table);
  table.add(kTruePose);
  table.add(kEstimatedPose);
  table.add(kDeadReckonedPose);
  table.add(kActive);
  addMapColumns(table, mapping.grid);
  SlamSystem slam(SlamConfig{}, camera, mapping, capacity);
  std::vector<const RenderScene*> scenes(1, &scene);
  Drive run;
  run.truth.resize(drifts.size());
  run.estimate.resize(drifts.size());
  run.dead_reckoning.resize(drifts.size());
  for (int32_t s = 0; s < capacity; ++s) {
    table.get(kActive)[s] = 1;
    table.get(kTruePose)[s] = kStart;
    table.get(kEstimatedPose)[s] = kStart;
    table.get(kDeadReckonedPose)[s] = kStart;
    resetMap(table, s, kStart, mapping.grid);
    slam.start(s);
  }
  const auto observe = [&] {
    renderSystem(camera, scenes, table);
    slam.run(table);
    mappingSystem(camera, mapping, table);
    for (int32_t s = 0; s < capacity; ++s) {
      run.truth[static_cast<size_t>(s)].push_back(table.get(kTruePose)[s]);
      run.estimate[static_cast<size_t>(s)].push_back(table.get(kEstimatedPose)[s]);
      run.dead_reckoning[static_cast<size_t>(s)].push_back(table.get(kDeadReckonedPose)[s]);
    }
  };
  observe();
  for (const Action a : loopActions()) {
    for (int32_t s = 0; s < capacity; ++s) {
      const Drift& d = drifts[static_cast<size_t>(s)];
      Pose& truth = table.get(kTruePose)[s];
      truth = applied(truth, a, d.stretch, d.bias);
      Pose& estimate = table.get(kEstimatedPose)[s];
      estimate = applied(estimate, a);
      Pose& dead = table.get(kDeadReckonedPose)[s];
      dead = applied(dead, a);
    }
    observe();
  }
  for (int32_t s = 0; s < capacity; ++s) {
    const auto map = table.slot(kMapOccupancy, s);
    run.maps.emplace_back(map.begin(), map.end());
    run.stats.push_back(slam.stats(s));
    Table again(2);
    addMapColumns(again, mapping.grid);
    for (int32_t m = 0; m < 2; ++m) again.get(kMapOrigin)[m] = table.get(kMapOrigin)[s];
    slam.fuseKeyframes(s, SlamSystem::KeyframePoses::kCorrected, again, 0);
    slam.fuseKeyframes(s, SlamSystem::KeyframePoses::kDeadReckoned, again, 1);
    run.corrected_maps.emplace_back(again.slot(kMapOccupancy, 0).begin(),
                                    again.slot(kMapOccupancy, 0).end());
    run.uncorrected_maps.emplace_back(again.slot(kMapOccupancy, 1).begin(),
                                      again.slot(kMapOccupancy, 1).end());
  }
  return run;
}

float positionError(const Pose& a, const Pose& b) { return length(a.position - b.position); }
float yawError(const Pose& a, const Pose& b) { return std::abs(wrapYaw(a.yaw - b.yaw)); }

float rmse(const std::vector<Pose>& a, const std::vector<Pose>& b) {
  double sum = 0;
  for (size_t i = 0; i < a.size(); ++i) sum += std::pow(positionError(a[i], b[i]), 2);
  return static_cast<float>(std::sqrt(sum / static_cast<double>(a.size())));
}

TEST(SlamTest, PoseConversionsInvertAndForwardIsTheFirstAxis) {
  const Pose p{{1.5f, 0.2f, -2.0f}, 0.7f};
  const slam::Pose2 q = toPose2(p);
  EXPECT_FLOAT_EQ(static_cast<float>(q.x), 1.5f);
  EXPECT_FLOAT_EQ(static_cast<float>(q.y), -2.0f);
  const Vec3f f = forwardOf(p.yaw);
  EXPECT_NEAR(std::cos(q.theta), f.x, 1e-6);
  EXPECT_NEAR(std::sin(q.theta), f.z, 1e-6);
  const Pose back = fromPose2(q, 0.2f);
  EXPECT_NEAR(back.yaw, p.yaw, 1e-6);
  EXPECT_EQ(back.position.y, 0.2f);
}

TEST(SlamTest, WithoutNoiseTheTrajectoryIsLeftAsItWas) {
  const Drive run = drive({Drift{}}, 2);
  const SlamStats& stats = run.stats[0];
  EXPECT_GT(stats.keyframes, 40);
  EXPECT_GT(stats.trusted_matches, stats.keyframes * 8 / 10);
  for (size_t t = 0; t < run.truth[0].size(); ++t) {
    EXPECT_LT(positionError(run.estimate[0][t], run.truth[0][t]), 1e-4f) << "step " << t;
    EXPECT_LT(yawError(run.estimate[0][t], run.truth[0][t]), 1e-5f) << "step " << t;
  }
}

TEST(SlamTest, CorrectsTheDriftOfDeadReckoningAndClosesTheLoop) {
  // Every turn 1.5 degrees more than meant and every step 3% longer: dead reckoning is off by
  // tens of centimetres by the end of the loop.
  const Drive run = drive({Drift{1.03f, 0.026f}}, 2);
  const float slam_ate = rmse(run.estimate[0], run.truth[0]);
  const float dead_ate = rmse(run.dead_reckoning[0], run.truth[0]);
  EXPECT_GT(dead_ate, 0.25f);
  EXPECT_LT(slam_ate, 0.02f) << "dead reckoning " << dead_ate;
  EXPECT_LT(positionError(run.estimate[0].back(), run.truth[0].back()), 0.02f);
  EXPECT_GE(run.stats[0].loop_closures, 1);
}

// Intersection over union of two maps' occupied cells.
double occupiedIou(const std::vector<uint8_t>& a, const std::vector<uint8_t>& b) {
  int64_t both = 0, either = 0;
  const auto occupied = static_cast<uint8_t>(MapCell::kOccupied);
  for (size_t i = 0; i < a.size(); ++i) {
    both += a[i] == occupied && b[i] == occupied;
    either += a[i] == occupied || b[i] == occupied;
  }
  return either > 0 ? static_cast<double>(both) / static_cast<double>(either) : 0.0;
}

// The same keyframes fused at corrected poses give the walls of the noiseless drive; at their
// dead-reckoned poses, smeared ones.
TEST(SlamTest, KeyframesFusedAtCorrectedPosesMatchTheNoiselessMap) {
  const Drive exact = drive({Drift{}}, 2);
  const Drive noisy = drive({Drift{1.03f, 0.026f}}, 2);
  // Without noise both placements are the truth's.
  EXPECT_EQ(exact.corrected_maps[0], exact.uncorrected_maps[0]);
  const double corrected = occupiedIou(noisy.corrected_maps[0], exact.corrected_maps[0]);
  const double uncorrected = occupiedIou(noisy.uncorrected_maps[0], exact.corrected_maps[0]);
  EXPECT_GT(corrected, 0.8) << "uncorrected " << uncorrected;  // 0.91 and 0.24 measured
  EXPECT_LT(uncorrected, 0.5) << "corrected " << corrected;
}

TEST(SlamTest, ResultsDoNotDependOnThreadsOrBatch) {
  const std::vector<Drift> drifts = {{1.03f, 0.026f}, {0.98f, -0.02f}, {1.0f, 0.01f}};
  const Drive batch = drive(drifts, 2);
  for (size_t s = 0; s < drifts.size(); ++s) {
    const Drive alone = drive({drifts[s]}, 1);
    ASSERT_EQ(alone.estimate[0].size(), batch.estimate[s].size());
    for (size_t t = 0; t < alone.estimate[0].size(); ++t) {
      EXPECT_EQ(alone.estimate[0][t].position.x, batch.estimate[s][t].position.x);
      EXPECT_EQ(alone.estimate[0][t].position.z, batch.estimate[s][t].position.z);
      EXPECT_EQ(alone.estimate[0][t].yaw, batch.estimate[s][t].yaw);
    }
    EXPECT_EQ(alone.maps[0], batch.maps[s]) << "slot " << s;
    EXPECT_EQ(alone.stats[0].loop_closures, batch.stats[s].loop_closures);
  }
}

}  // namespace
}  // namespace cow
