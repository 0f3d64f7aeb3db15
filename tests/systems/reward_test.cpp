#include "systems/reward.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "components/action.hpp"
#include "components/actuation.hpp"
#include "components/episode.hpp"
#include "components/pose.hpp"
#include "engine/error.hpp"
#include "tests/systems/action_test_scenes.hpp"

namespace cow {
namespace {

using testing::dividedMesh;
using testing::openMesh;

// Slots of one scene with the reward columns; poses are set by hand (as act would).
struct RewardWorld {
  Table table;
  std::vector<const NavMesh*> meshes;
  ActScratch scratch;
  RewardSetup setup;
  std::vector<std::vector<Vec3f>> view_points;

  RewardWorld(int32_t capacity, const NavMesh& mesh, RewardTask task, RewardConfig values = {})
      : table(capacity),
        meshes{&mesh},
        scratch(meshes),
        setup(rewardSetupFor(task, values)),
        view_points(static_cast<size_t>(capacity)) {
    for (int32_t& a : table.add(kActive)) a = 1;
    table.add(kSceneIndex);
    table.add(kAction);
    table.add(kTruePose);
    addRewardColumns(table, setup.grid);
  }
  void start(int32_t s, Pose p, float geodesic = kInfinity) {
    table.get(kTruePose)[s] = p;
    table.get(kAction)[s] = kNoAction;
    resetRewards(table, s, p, setup.grid, geodesic);
  }
  // The slot executed `a` and is now at (x, z).
  void moved(int32_t s, float x, float z, Action a = Action::kMoveForward) {
    table.get(kTruePose)[s].position = {x, 0, z};
    table.get(kAction)[s] = static_cast<int32_t>(a);
  }
  void step() { rewardSystem(setup, view_points, scratch, table); }
  float reward(int32_t s) const { return table.get(kReward)[s]; }
  float total(int32_t s) const { return table.get(kEpisodeReturn)[s]; }
  int32_t visited(int32_t s) const { return table.get(kVisitedCount)[s]; }
  static constexpr float kInfinity = std::numeric_limits<float>::infinity();
};

TEST(RewardTask, NamesRoundTripAndUnknownIsAnError) {
  for (RewardTask t : {RewardTask::kNone, RewardTask::kExplore, RewardTask::kObjectNav})
    EXPECT_EQ(rewardTaskFromString(toString(t), "task"), t);
  EXPECT_THROW(rewardTaskFromString("swim", "task"), Error);
}

TEST(ExploreReward, CountsEveryCellTheWalkCrossesOnce) {
  RewardWorld w(2, openMesh(), RewardTask::kExplore);
  w.start(0, {{1.0f, 0, 2.0f}, 0});
  EXPECT_EQ(w.visited(0), 1);
  // 0.25 m along +x from a cell centre: into two new 0.125 m cells.
  w.moved(0, 1.25f, 2.0f);
  w.step();
  EXPECT_FLOAT_EQ(w.reward(0), 2 * 0.1f - 0.01f);
  EXPECT_EQ(w.visited(0), 3);
  // A turn enters nothing.
  w.moved(0, 1.25f, 2.0f, Action::kTurnLeft);
  w.step();
  EXPECT_FLOAT_EQ(w.reward(0), -0.01f);
  // Back over the same cells: nothing new.
  w.moved(0, 1.0f, 2.0f);
  w.step();
  EXPECT_FLOAT_EQ(w.reward(0), -0.01f);
  // One metre along -z at once (a slide, a teleport): eight cells.
  w.moved(0, 1.0f, 1.0f);
  w.step();
  EXPECT_FLOAT_EQ(w.reward(0), 8 * 0.1f - 0.01f);
  EXPECT_EQ(w.visited(0), 11);
  EXPECT_NEAR(w.total(0), 0.19f - 0.01f - 0.01f + 0.79f, 1e-6f);
  // Slot 1 never acted: no reward at all.
  w.start(1, {{3.0f, 0, 2.0f}, 0});
  w.step();
  EXPECT_EQ(w.reward(1), 0.0f);
  EXPECT_EQ(w.total(1), 0.0f);
}

TEST(ExploreReward, ValuesAndCellSizeComeFromTheConfig) {
  RewardConfig values;
  values.explore_new_cell = 1.0f;
  values.explore_step = -0.5f;
  values.explore_cell_m = 0.25f;
  RewardWorld w(1, openMesh(), RewardTask::kExplore, values);
  w.start(0, {{1.0f, 0, 2.0f}, 0});
  w.moved(0, 1.25f, 2.0f);  // one 0.25 m cell
  w.step();
  EXPECT_FLOAT_EQ(w.reward(0), 1.0f - 0.5f);
  w.table.get(kActive)[0] = 0;  // an inactive slot is left alone
  w.moved(0, 2.0f, 2.0f);
  w.step();
  EXPECT_FLOAT_EQ(w.reward(0), 0.5f);
}

TEST(ObjectNavReward, RewardsTheGeodesicProgress) {
  RewardConfig values;
  values.objectnav_progress = 2.0f;
  RewardWorld w(2, openMesh(), RewardTask::kObjectNav, values);
  const Vec3f goal{5.0f, 0, 2.0f};
  w.view_points[0] = {goal};
  w.start(0, {{1.0f, 0, 2.0f}, 0}, 4.0f);
  w.moved(0, 1.25f, 2.0f);
  w.step();
  EXPECT_NEAR(w.reward(0), -0.001f + 2.0f * 0.25f, 1e-4f);
  w.moved(0, 1.0f, 2.0f);  // away again
  w.step();
  EXPECT_NEAR(w.reward(0), -0.001f - 2.0f * 0.25f, 1e-4f);
  EXPECT_NEAR(w.table.get(kRewardGeodesic)[0], 4.0f, 1e-4f);
  // No goal view points: no distance, only the step reward.
  w.start(1, {{1.0f, 0, 2.0f}, 0});
  w.moved(1, 1.25f, 2.0f);
  w.step();
  EXPECT_FLOAT_EQ(w.reward(1), -0.001f);
}

TEST(ObjectNavReward, NoProgressRewardWithoutAPath) {
  RewardWorld w(1, dividedMesh(), RewardTask::kObjectNav);
  w.view_points[0] = {{5.0f, 0, 2.0f}};  // beyond the divider
  w.start(0, {{1.0f, 0, 2.0f}, 0});
  w.moved(0, 1.25f, 2.0f);
  w.step();
  EXPECT_FLOAT_EQ(w.reward(0), -0.001f);
  EXPECT_TRUE(std::isinf(w.table.get(kRewardGeodesic)[0]));
  addTerminalReward(w.table, 0, 2.5f);
  EXPECT_FLOAT_EQ(w.reward(0), 2.499f);
  EXPECT_FLOAT_EQ(w.total(0), 2.499f);
}

}  // namespace
}  // namespace cow
