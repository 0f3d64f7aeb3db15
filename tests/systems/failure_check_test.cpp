#include "systems/failure_check.hpp"

#include <gtest/gtest.h>

#include <cstring>
#include <vector>

#include "components/action.hpp"
#include "components/actuation.hpp"
#include "components/episode.hpp"
#include "components/observation.hpp"
#include "components/odometry.hpp"
#include "systems/act.hpp"
#include "systems/odometry.hpp"
#include "systems/render.hpp"
#include "systems/sensor_noise.hpp"
#include "tests/systems/action_test_scenes.hpp"

namespace cow {
namespace {

constexpr int32_t kH = 8, kW = 10, kPixels = kH * kW;

// A table with [kH, kW] depth images, every slot active, having just moved forward.
struct Frames {
  Table table;
  Config config = presetConfig("habitat-like");

  explicit Frames(int32_t capacity, PreviousFrame previous = PreviousFrame::kCopied)
      : table(capacity) {
    table.add(kDepth, {kH, kW});
    for (int32_t& a : table.add(kActive)) a = 1;
    addFailureCheckColumns(table, previous);
    for (int32_t s = 0; s < capacity; ++s) executed(s, Action::kMoveForward);
  }
  void executed(int32_t s, Action a) {
    table.slot(kExecutedAction, s)[0] = static_cast<int32_t>(a);
  }
  std::span<float> depth(int32_t s) { return table.slot(kDepth, s); }
  void fill(int32_t s, float value) {
    for (float& d : depth(s)) d = value;
  }
  int32_t failed(int32_t s) { return table.slot(kActionFailed, s)[0]; }
  void check() { failureCheckSystem(config, table); }
};

TEST(FailureCheck, AddsPreviousDepthOfDepthShape) {
  Frames f(2);
  EXPECT_EQ(f.table.info(kPreviousDepth.name).slot_shape, (std::vector<int64_t>{kH, kW}));
  EXPECT_EQ(f.table.slot(kPreviousDepthValid, 1)[0], 0);
}

TEST(FailureCheck, IdenticalDepthAfterForwardIsFailed) {
  Frames f(1);
  f.fill(0, 2.0f);
  for (int i = 0; i < kPixels; i += 7) f.depth(0)[i] = 0.5f + 0.1f * static_cast<float>(i % 5);
  f.check();
  EXPECT_EQ(f.failed(0), 0);  // the first frame has nothing to compare with
  f.check();
  EXPECT_EQ(f.failed(0), 1);
  // A reset (a new episode in the slot) forgets the frame and the action.
  resetFailureCheck(f.table, 0);
  EXPECT_EQ(f.table.slot(kExecutedAction, 0)[0], kNoAction);
  f.executed(0, Action::kMoveForward);
  f.check();
  EXPECT_EQ(f.failed(0), 0);
  f.check();
  EXPECT_EQ(f.failed(0), 1);
}

TEST(FailureCheck, ShiftedSceneIsNotFailed) {
  Frames f(1);
  f.fill(0, 2.0f);
  f.check();
  f.fill(0, 1.75f);  // a wall 0.25 m closer: mean 0.25, std 0
  f.check();
  EXPECT_EQ(f.failed(0), 0);
}

TEST(FailureCheck, TurnsAndStopAreNeverFailed) {
  Frames f(3);
  for (int32_t s = 0; s < 3; ++s) f.fill(s, 1.0f);
  f.executed(1, Action::kTurnLeft);
  f.executed(2, Action::kStop);
  f.check();
  f.check();
  EXPECT_EQ(f.failed(0), 1);
  EXPECT_EQ(f.failed(1), 0);
  EXPECT_EQ(f.failed(2), 0);
  f.executed(0, Action::kTurnRight);
  f.check();
  EXPECT_EQ(f.failed(0), 0);
  f.executed(0, static_cast<Action>(kNoAction));
  f.check();
  EXPECT_EQ(f.failed(0), 0);
}

TEST(FailureCheck, ThresholdIsStrictOnTheMean) {
  Frames f(3);
  f.config.failure_threshold_m = 0.125f;  // binary fractions, so every difference is exact
  for (int32_t s = 0; s < 3; ++s) f.fill(s, 1.0f);
  f.check();
  f.fill(0, 1.125f);   // mean exactly the threshold: not below it
  f.fill(1, 1.0625f);  // half of it
  f.fill(2, 0.875f);   // the threshold, closer
  f.check();
  EXPECT_EQ(f.failed(0), 0);
  EXPECT_EQ(f.failed(1), 1);
  EXPECT_EQ(f.failed(2), 0);
}

TEST(FailureCheck, StdAloneCanClearIt) {
  Frames f(2);
  f.config.failure_threshold_m = 0.1f;
  for (int32_t s = 0; s < 2; ++s) f.fill(s, 2.0f);
  f.check();
  // 10 % of the pixels 0.5 m closer (an object in front): mean 0.05, std 0.5 * sqrt(0.09) = 0.15.
  for (int i = 0; i < kPixels; i += 10) f.depth(0)[i] = 1.5f;
  // 10 % of the pixels 0.2 m closer: mean 0.02, std 0.06, both below: failed.
  for (int i = 0; i < kPixels; i += 10) f.depth(1)[i] = 1.8f;
  f.check();
  EXPECT_EQ(f.failed(0), 0);
  EXPECT_EQ(f.failed(1), 1);
}

TEST(FailureCheck, OnlyPixelsValidInBothCount) {
  Frames f(2);
  f.fill(0, 3.0f);
  f.fill(1, 0.0f);
  for (int i = 0; i < kPixels / 2; ++i) f.depth(0)[i] = 0.0f;  // half the view sees nothing
  f.check();
  // The pixels that were empty now see something near, the others are unchanged: only the
  // unchanged ones are valid in both frames, so the move did nothing.
  for (int i = 0; i < kPixels / 2; ++i) f.depth(0)[i] = 0.4f;
  f.check();
  EXPECT_EQ(f.failed(0), 1);
  // Nothing valid at all: no evidence of failure.
  EXPECT_EQ(f.failed(1), 0);
}

TEST(FailureCheck, InactiveSlotsAreLeftAlone) {
  Frames f(2);
  f.fill(0, 1.0f);
  f.fill(1, 1.0f);
  f.check();
  f.check();
  ASSERT_EQ(f.failed(1), 1);
  f.table.slot(kActive, 1)[0] = 0;
  f.fill(1, 5.0f);
  f.check();
  EXPECT_EQ(f.failed(1), 1);                            // not re-judged
  EXPECT_EQ(f.table.slot(kPreviousDepth, 1)[0], 1.0f);  // its previous frame is kept
  EXPECT_EQ(f.failed(0), 1);
}

// Frames the depth noise gave, kept in 16 bits of disparity: judged as from a copy, and the
// frame read back is the copy's bits.
TEST(FailureCheck, AFrameKeptInDisparityJudgesAsItsCopy) {
  Frames copied(4), disparity(4, PreviousFrame::kDisparity);
  EXPECT_FALSE(disparity.table.has(kPreviousDepth.name));
  EXPECT_EQ(disparity.table.info(kPreviousDisparity.name).slot_shape,
            (std::vector<int64_t>{kH, kW}));
  EXPECT_EQ(disparity.table.info(kPreviousDisparity.name).element_size, 2u);
  // Per slot and step, a depth before noise: the same wall (failed), a wall 0.25 m nearer, a
  // step towards one object, and half the view gone.
  const auto scene = [](int32_t slot, int step, int pixel) {
    const float wall = 2.0f - (slot == 1 ? 0.25f * static_cast<float>(step) : 0.0f);
    if (slot == 2 && pixel % 10 == 0) return wall - 0.6f * static_cast<float>(step);
    if (slot == 3 && step % 2 == 1 && pixel < kPixels / 2) return 0.0f;
    return wall + 0.01f * static_cast<float>(pixel % 7);
  };
  for (int step = 0; step < 4; ++step) {
    for (Frames* f : {&copied, &disparity})
      for (int32_t s = 0; s < 4; ++s)
        for (int i = 0; i < kPixels; ++i) f->depth(s)[i] = quantizeDisparity(scene(s, step, i));
    copied.check();
    disparity.check();
    for (int32_t s = 0; s < 4; ++s) {
      EXPECT_EQ(copied.failed(s), disparity.failed(s)) << s << " " << step;
      std::vector<float> read(kPixels);
      readingsOfDisparityUnits(disparity.table.slot(kPreviousDisparity, s).data(), read.data(),
                               read.size());
      const std::span<const float> copy = copied.table.slot(kPreviousDepth, s);
      EXPECT_EQ(std::memcmp(read.data(), copy.data(), kPixels * sizeof(float)), 0) << s;
    }
  }
  EXPECT_EQ(disparity.failed(0), 1);
  EXPECT_EQ(disparity.failed(1), 0);
  EXPECT_EQ(disparity.failed(2), 0);
}

TEST(FailureCheckDeathTest, AFrameNotFromTheNoiseCannotBeKeptInDisparity) {
  GTEST_FLAG_SET(death_test_style, "threadsafe");  // the check runs on TBB's threads
  Frames f(1, PreviousFrame::kDisparity);
  f.fill(0, 1.0f);  // not a level of the noise
  EXPECT_DEATH(f.check(), "internal error");
}

// The systems together on a rendered room: act, render, failure_check, odometry, in tick order.
TEST(FailureCheck, RenderedWalkIntoWall) {
  const Scene scene = testing::walledFloor(true);
  const NavMesh mesh = NavMesh::build(scene);
  const RenderScene render_scene(scene);
  const std::vector<const NavMesh*> meshes{&mesh};
  const std::vector<const RenderScene*> render_scenes{&render_scene};
  ActScratch scratch(meshes);

  Camera camera;
  camera.width = 32;
  camera.height = 24;
  Config config = presetConfig("habitat-like");
  config.collision = CollisionMode::kSlide;
  Table table(1);
  for (int32_t& a : table.add(kActive)) a = 1;
  table.add(kSceneIndex);
  addRenderColumns(camera, table);
  addActColumns(table);
  addFailureCheckColumns(table);
  addOdometryColumns(table);

  // Facing +x, 0.65 m short of the divider's face at x = 2.95: the wall fills the view.
  const Pose start{{2.30f, 0.0f, 2.0f}, -kPi / 2};
  table.slot(kTruePose, 0)[0] = start;
  resetActuationStream(table, 0, 0, 0);
  resetFailureCheck(table, 0);
  resetOdometry(table, 0, start);
  table.slot(kAction, 0)[0] = static_cast<int32_t>(Action::kMoveForward);

  std::vector<int32_t> failed, collided, success;
  std::vector<float> estimate_x;
  for (int t = 0; t < 5; ++t) {
    renderSystem(camera, render_scenes, table);
    failureCheckSystem(config, table);
    odometrySystem(config, table);
    failed.push_back(table.slot(kActionFailed, 0)[0]);
    estimate_x.push_back(table.slot(kEstimatedPose, 0)[0].position.x);
    actSystem(config, meshes, scratch, table);
    collided.push_back(table.slot(kCollided, 0)[0]);
    success.push_back(table.slot(kActionSuccess, 0)[0]);
  }
  // The clearance is about 0.2 m: the first step moves freely, the second reaches the wall's
  // clearance, the third and later ones do nothing.
  EXPECT_EQ(collided, (std::vector<int32_t>{0, 1, 1, 1, 1}));
  EXPECT_EQ(success, (std::vector<int32_t>{1, 1, 0, 0, 0}));
  // Frame t judges the action of tick t - 1: t = 0 has no previous frame, t = 1 and 2 see the
  // moves, t = 3 and 4 see identical images.
  EXPECT_EQ(failed, (std::vector<int32_t>{0, 0, 0, 1, 1}));
  // Odometry integrates the intended 0.25 m for the two moves it did not see fail (one of them
  // was cut short: the estimate runs ahead of the truth), then stops.
  EXPECT_FLOAT_EQ(estimate_x[0], start.position.x);
  EXPECT_NEAR(estimate_x[1], start.position.x + 0.25f, 1e-5f);
  EXPECT_NEAR(estimate_x[2], start.position.x + 0.5f, 1e-5f);
  EXPECT_EQ(estimate_x[3], estimate_x[2]);
  EXPECT_EQ(estimate_x[4], estimate_x[2]);
  EXPECT_LT(table.slot(kTruePose, 0)[0].position.x, estimate_x[4] - 0.01f);
}

}  // namespace
}  // namespace cow
