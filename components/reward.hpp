// The training rewards of the running episode, kept by the reward system (after act and
// metrics, systems/reward.hpp) so that a training loop and an evaluation read one definition.
#pragma once

#include <cstdint>

#include "engine/math.hpp"
#include "engine/table.hpp"

namespace cow {

// Which reward the world computes: none (evaluation only), CoW's count reward for exploration,
// or habitat-lab's ObjectNav shaping (Config::reward holds the values).
enum class RewardTask : int32_t { kNone = 0, kExplore = 1, kObjectNav = 2 };

// The reward of the slot's last executed action (0 on a new episode's first tick).
inline constexpr ColumnKey<float> kReward{"reward"};
// The episode's rewards summed so far.
inline constexpr ColumnKey<float> kEpisodeReturn{"episode_return"};
// [cells / 8] uint8, a bit per cell of the counting grid (mapGridFor(explore_cell_m)), row-major,
// bit (cell & 7) of byte (cell >> 3): 1 once the true position has been in the cell.
inline constexpr ColumnKey<uint8_t> kVisitedCells{"visited_cells"};
// World (x, z) of the counting grid's cell (0, 0) low corner: the start is the grid's centre.
inline constexpr ColumnKey<Vec2f> kVisitedOrigin{"visited_origin"};
// Cells the episode has been in so far, the start's included.
inline constexpr ColumnKey<int32_t> kVisitedCount{"visited_count"};
// True (x, z) at the end of the previous tick: the segment walked this tick starts there.
inline constexpr ColumnKey<Vec2f> kVisitedPrevious{"visited_previous"};
// Geodesic distance from the true position to the nearest goal view point at the end of the
// previous tick, metres (+inf: no path); the ObjectNav shaping rewards its decrease.
inline constexpr ColumnKey<float> kRewardGeodesic{"reward_geodesic"};

}  // namespace cow
