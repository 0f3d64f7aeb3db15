// The reward system: the training reward of every active slot's executed action, computed in
// the tick (after act and metrics) so that a training loop and an evaluation share one
// definition (components/reward.hpp holds its columns, Config::reward its values).
// - explore, CoW's count reward: explore_step for every action, plus explore_new_cell for each
//   cell of the counting grid (explore_cell_m cells centred on the start) that the true position
//   enters for the first time in the episode. The cells entered are every cell the segment
//   walked this tick crosses (a 0.25 m move over 0.125 m cells enters two), the start's cell
//   counts as visited from the start, and a turn or a blocked move enters none.
// - objectnav, habitat-lab's shaping: objectnav_step for every action, plus objectnav_progress
//   times the decrease of the geodesic distance to the nearest goal view point (0 while either
//   distance is infinite), plus objectnav_success when the episode ends in success under the
//   run's headline definition (added by the world when it measures the ended episode).
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "components/map.hpp"
#include "components/pose.hpp"
#include "components/reward.hpp"
#include "engine/config.hpp"
#include "engine/table.hpp"
#include "scenes/navmesh.hpp"
#include "systems/act.hpp"

namespace cow {

// "none", "explore", "objectnav".
std::string_view toString(RewardTask task);
// The task a name gives; cow::Error(where, ...) listing the names for any other.
RewardTask rewardTaskFromString(std::string_view name, const std::string& where);

// The reward system's settings: the task, its values and the counting grid.
struct RewardSetup {
  RewardTask task = RewardTask::kNone;
  RewardConfig values;
  MapGrid grid = mapGridFor(RewardConfig{}.explore_cell_m);
};
RewardSetup rewardSetupFor(RewardTask task, const RewardConfig& values);

// Adds the components/reward.hpp columns for `grid`, zero-initialised.
void addRewardColumns(Table& table, const MapGrid& grid);

// Starts `slot`'s episode at `start`: reward and return 0, only the start's cell visited, the
// goal's geodesic distance `geodesic_start_m` (+inf when unreachable).
void resetRewards(Table& table, int32_t slot, const Pose& start, const MapGrid& grid,
                  float geodesic_start_m);

// For every active slot whose kAction is an action (not kNoAction, a new episode's first tick:
// its reward is 0): kReward = the task's reward of the action just executed (kTruePose is the
// pose after it), added to kEpisodeReturn; updates the visited cells (every task). objectnav
// asks `queries` (the act system's, on the navmesh of the slot's kSceneIndex) for the distance
// to view_points[slot]. Each slot depends only on its own columns. Returns the slots processed.
int64_t rewardSystem(const RewardSetup& setup, std::span<const std::vector<Vec3f>> view_points,
                     ActScratch& queries, Table& table);

// Adds `bonus` to the slot's kReward and kEpisodeReturn (the success reward at the episode's end).
void addTerminalReward(Table& table, int32_t slot, float bonus);

}  // namespace cow
