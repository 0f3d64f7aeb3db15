#include "systems/reward.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <string>

#include "components/action.hpp"
#include "components/actuation.hpp"
#include "components/episode.hpp"
#include "engine/error.hpp"
#include "engine/trace.hpp"
#include "systems/grid_walk.hpp"
#include "systems/metrics.hpp"

namespace cow {
namespace {

constexpr std::string_view kTaskNames[] = {"none", "explore", "objectnav"};

// Slots per task: a geodesic query costs tens of microseconds, a cell walk far less.
constexpr int32_t kGrain = 4;

// The counting grid's cell coordinates of world (x, z), in cells (fractional).
struct GridPoint {
  float u, v;
};
GridPoint gridPoint(Vec2f origin, float cell_m, float x, float z) {
  return {(x - origin.x) / cell_m, (z - origin.y) / cell_m};
}

// Marks the cell visited; true when it was not before. Cells off the grid are never counted.
bool visit(std::span<uint8_t> bits, const MapGrid& grid, int32_t col, int32_t row) {
  if (!grid.contains(col, row)) return false;
  const int32_t cell = grid.index(col, row);
  uint8_t& byte = bits[static_cast<size_t>(cell >> 3)];
  const auto bit = static_cast<uint8_t>(1u << (cell & 7));
  if ((byte & bit) != 0) return false;
  byte |= bit;
  return true;
}

int64_t visitedBytes(const MapGrid& grid) { return (grid.cells() + 7) / 8; }

}  // namespace

std::string_view toString(RewardTask task) { return kTaskNames[static_cast<int32_t>(task)]; }

RewardTask rewardTaskFromString(std::string_view name, const std::string& where) {
  for (int32_t i = 0; i < 3; ++i)
    if (kTaskNames[i] == name) return static_cast<RewardTask>(i);
  throw Error(where, "unknown task '" + std::string(name) + "' (known: explore, objectnav)");
}

RewardSetup rewardSetupFor(RewardTask task, const RewardConfig& values) {
  return {task, values, mapGridFor(values.explore_cell_m)};
}

void addRewardColumns(Table& table, const MapGrid& grid) {
  table.add(kReward);
  table.add(kEpisodeReturn);
  table.add(kVisitedCells, {visitedBytes(grid)});
  table.add(kVisitedOrigin);
  table.add(kVisitedCount);
  table.add(kVisitedPrevious);
  table.add(kRewardGeodesic);
}

void resetRewards(Table& table, int32_t slot, const Pose& start, const MapGrid& grid,
                  float geodesic_start_m) {
  const auto s = static_cast<size_t>(slot);
  table.get(kReward)[s] = 0;
  table.get(kEpisodeReturn)[s] = 0;
  std::span<uint8_t> bits = table.slot(kVisitedCells, slot);
  std::fill(bits.begin(), bits.end(), uint8_t{0});
  // The start is the centre of cell (size / 2, size / 2), as on the agent's map.
  const float to_centre = (static_cast<float>(grid.size / 2) + 0.5f) * grid.cell_m;
  const Vec2f origin{start.position.x - to_centre, start.position.z - to_centre};
  table.get(kVisitedOrigin)[s] = origin;
  table.get(kVisitedPrevious)[s] = Vec2f{start.position.x, start.position.z};
  visit(bits, grid, grid.size / 2, grid.size / 2);
  table.get(kVisitedCount)[s] = 1;
  table.get(kRewardGeodesic)[s] = geodesic_start_m;
}

int64_t rewardSystem(const RewardSetup& setup, std::span<const std::vector<Vec3f>> view_points,
                     ActScratch& queries, Table& table) {
  const int32_t capacity = table.capacity();
  const std::span<const int32_t> active = table.get(kActive);
  const std::span<const int32_t> action = table.get(kAction);
  const std::span<const int32_t> scene = table.get(kSceneIndex);
  const std::span<const Pose> pose = table.get(kTruePose);
  const std::span<float> reward = table.get(kReward);
  const std::span<float> episode_return = table.get(kEpisodeReturn);
  const std::span<const Vec2f> origin = table.get(kVisitedOrigin);
  const std::span<Vec2f> previous = table.get(kVisitedPrevious);
  const std::span<int32_t> count = table.get(kVisitedCount);
  const std::span<float> geodesic = table.get(kRewardGeodesic);
  const MapGrid& grid = setup.grid;
  const RewardConfig& v = setup.values;
  const bool objectnav = setup.task == RewardTask::kObjectNav;
  int64_t processed = 0;
  for (int32_t s = 0; s < capacity; ++s) processed += active[s] != 0 && action[s] != kNoAction;
  tbb::parallel_for(
      tbb::blocked_range<int32_t>(0, capacity, kGrain),
      traced([&](const tbb::blocked_range<int32_t>& r) {
        for (int32_t s = r.begin(); s != r.end(); ++s) {
          const auto i = static_cast<size_t>(s);
          if (active[i] == 0) continue;
          if (action[i] == kNoAction) {
            reward[i] = 0;  // a new episode's first tick executes nothing
            continue;
          }
          const Vec3f p = pose[i].position;
          const GridPoint a = gridPoint(origin[i], grid.cell_m, previous[i].x, previous[i].y);
          const GridPoint b = gridPoint(origin[i], grid.cell_m, p.x, p.z);
          const std::span<uint8_t> bits = table.slot(kVisitedCells, s);
          int32_t entered = 0;
          walkSegmentCells(a.u, a.v, b.u, b.v, [&](int32_t col, int32_t row) {
            entered += visit(bits, grid, col, row);
          });
          count[i] += entered;
          previous[i] = Vec2f{p.x, p.z};
          float r_t = 0;
          if (objectnav) {
            const std::vector<Vec3f>& goals = view_points[i];
            const float now =
                goals.empty()
                    ? kInfiniteDistance
                    : queries.query(static_cast<size_t>(scene[i])).geodesicDistanceToAny(p, goals);
            const float before = geodesic[i];
            r_t = v.objectnav_step;
            if (std::isfinite(before) && std::isfinite(now))
              r_t += v.objectnav_progress * (before - now);
            geodesic[i] = now;
          } else if (setup.task == RewardTask::kExplore) {
            r_t = v.explore_step + v.explore_new_cell * static_cast<float>(entered);
          }
          reward[i] = r_t;
          episode_return[i] += r_t;
        }
      }));
  return processed;
}

void addTerminalReward(Table& table, int32_t slot, float bonus) {
  table.get(kReward)[static_cast<size_t>(slot)] += bonus;
  table.get(kEpisodeReturn)[static_cast<size_t>(slot)] += bonus;
}

}  // namespace cow
