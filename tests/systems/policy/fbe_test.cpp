#include "systems/policy/fbe.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <functional>
#include <vector>

#include "components/actuation.hpp"
#include "components/episode.hpp"
#include "components/map.hpp"
#include "components/metrics.hpp"
#include "components/odometry.hpp"
#include "components/saliency.hpp"
#include "engine/rng.hpp"
#include "engine/threads.hpp"

namespace cow {
namespace {

const MapGrid kGrid;  // the default: 256 x 256 cells of 0.125 m

constexpr uint8_t kUnknown = static_cast<uint8_t>(MapCell::kUnknown);
constexpr uint8_t kFree = static_cast<uint8_t>(MapCell::kFree);
constexpr uint8_t kOccupied = static_cast<uint8_t>(MapCell::kOccupied);
constexpr Vec2f kOrigin{-16.0f, -16.0f};  // the world origin is the centre of the map

// A batch with the columns the policy reads and writes, every slot active, maps unknown.
struct Batch {
  Table table;
  FbeScratch scratch;

  explicit Batch(int32_t capacity) : table(capacity), scratch(capacity) {
    auto active = table.add(kActive);
    table.add(kEstimatedPose);
    auto origin = table.add(kMapOrigin);
    table.add(kMapOccupancy, {kGrid.size, kGrid.size});
    table.add(kMapBlocked, {blockedWords(kGrid)});
    table.add(kMapSaliency, {kGrid.size, kGrid.size});
    table.add(kMapResetRequest);
    table.add(kLocalizerFired);
    table.add(kAction);
    table.add(kMetricFallbacks, {kPolicyFallbackCount});
    addFbeColumns(table);
    for (int32_t s = 0; s < capacity; ++s) {
      active[static_cast<size_t>(s)] = 1;
      origin[static_cast<size_t>(s)] = kOrigin;
      resetFbe(table, s);
    }
  }
  std::span<uint8_t> occupancy(int32_t s) { return table.slot(kMapOccupancy, s); }
  std::span<uint64_t> blocked(int32_t s) { return table.slot(kMapBlocked, s); }
  void setBlockedTo(int32_t s, int32_t cell, bool on) {
    uint64_t& word = blocked(s)[static_cast<size_t>(cell >> 6)];
    const uint64_t bit = uint64_t{1} << (cell & 63);
    word = on ? word | bit : word & ~bit;
  }
  std::span<float> saliency(int32_t s) { return table.slot(kMapSaliency, s); }
  Pose& pose(int32_t s) { return table.slot(kEstimatedPose, s)[0]; }
  Action action(int32_t s) { return static_cast<Action>(table.slot(kAction, s)[0]); }
  FbeMode mode(int32_t s) { return static_cast<FbeMode>(table.slot(kFbeMode, s)[0]); }
  int32_t fallbacks(int32_t s, PolicyFallback f) {
    return table.slot(kMetricFallbacks, s)[static_cast<size_t>(f)];
  }
  void skipSpin(int32_t s) { table.slot(kFbeSpinLeft, s)[0] = 0; }
  void fillRect(int32_t s, int32_t col0, int32_t row0, int32_t col1, int32_t row1, uint8_t v) {
    for (int32_t r = row0; r <= row1; ++r)
      for (int32_t c = col0; c <= col1; ++c) occupancy(s)[kGrid.index(c, r)] = v;
  }
  // Blocked = occupied dilated by one cell (the 0.18 m agent radius at 0.125 m cells).
  void inflate(int32_t s) {
    auto occ = occupancy(s);
    for (int32_t r = 0; r < kGrid.size; ++r)
      for (int32_t c = 0; c < kGrid.size; ++c) {
        uint8_t b = 0;
        for (int32_t dr = -1; dr <= 1; ++dr)
          for (int32_t dc = -1; dc <= 1; ++dc) {
            const int32_t rr = r + dr, cc = c + dc;
            if (rr >= 0 && rr < kGrid.size && cc >= 0 && cc < kGrid.size &&
                occ[kGrid.index(cc, rr)] == kOccupied)
              b = 1;
          }
        setBlockedTo(s, kGrid.index(c, r), b != 0);
      }
  }
  void tick(FbeExplore explore = FbeExplore::kPlan) {
    fbePolicySystem(FbeConfig{}, scratch, table, explore);
  }
};

Vec3f cellPoint(int32_t col, int32_t row) {
  const Vec2f c = cellCentre(kGrid, kOrigin, kGrid.index(col, row));
  return {c.x, 0.0f, c.y};
}

// Executes an action exactly on a pose (no obstacles).
void integrate(Pose& pose, Action action) {
  if (action == Action::kMoveForward) pose.position = pose.position + forwardOf(pose.yaw) * 0.25f;
  if (action == Action::kTurnLeft) pose.yaw += degToRad(30.0f);
  if (action == Action::kTurnRight) pose.yaw -= degToRad(30.0f);
}

std::vector<int32_t> clusterCells(const FrontierWorkspace& f, int32_t k) {
  const FrontierCluster& c = f.clusters[static_cast<size_t>(k)];
  return {f.cells.begin() + c.first, f.cells.begin() + c.first + c.count};
}

TEST(Frontiers, DetectsAndClustersExactCells) {
  Batch b(1);
  // A 5x3 free block in unknown space: its 12 border cells are frontiers, the 3 inside not.
  b.fillRect(0, 10, 20, 14, 22, kFree);
  // Two free cells alone: a cluster of 2.
  b.fillRect(0, 100, 100, 101, 100, kFree);
  // Two diagonal free cells: 8-connected, one cluster of 2.
  b.occupancy(0)[kGrid.index(150, 150)] = kFree;
  b.occupancy(0)[kGrid.index(151, 151)] = kFree;
  // A free cell walled on its four sides, unknown only diagonally: not a frontier.
  b.occupancy(0)[kGrid.index(60, 60)] = kFree;
  for (const int32_t cell :
       {kGrid.index(59, 60), kGrid.index(61, 60), kGrid.index(60, 59), kGrid.index(60, 61)})
    b.occupancy(0)[cell] = kOccupied;
  // Free cells on the map's edge facing only the edge: not frontiers.
  b.fillRect(0, 0, 200, 2, 202, kFree);
  b.fillRect(0, 0, 199, 3, 199, kOccupied);
  b.fillRect(0, 0, 203, 3, 203, kOccupied);
  b.fillRect(0, 3, 200, 3, 202, kOccupied);
  const PlanGrid grid{kGrid, b.occupancy(0).data(), b.blocked(0).data()};

  FrontierWorkspace f;
  ASSERT_EQ(findFrontiers(grid, 3, f), 1);
  std::vector<int32_t> ring;
  for (int32_t r = 20; r <= 22; ++r)
    for (int32_t c = 10; c <= 14; ++c)
      if (r != 21 || c == 10 || c == 14) ring.push_back(kGrid.index(c, r));
  EXPECT_EQ(clusterCells(f, 0), ring);
  EXPECT_FLOAT_EQ(f.clusters[0].centroid.x, 12.0f);
  EXPECT_FLOAT_EQ(f.clusters[0].centroid.y, 21.0f);

  ASSERT_EQ(findFrontiers(grid, 1, f), 3);
  EXPECT_EQ(clusterCells(f, 0), ring);
  EXPECT_EQ(clusterCells(f, 1),
            (std::vector<int32_t>{kGrid.index(100, 100), kGrid.index(101, 100)}));
  EXPECT_EQ(clusterCells(f, 2),
            (std::vector<int32_t>{kGrid.index(150, 150), kGrid.index(151, 151)}));
}

// A 41x41-cell room (columns and rows 40..80) walled all round, with a 5-cell gap to unknown in
// its west wall (rows 58..62) and a 4-cell gap in its north wall (columns 70..73); plus a free
// 3x3 island out in the unknown.
void twoGapRoom(Batch& b, int32_t s) {
  b.fillRect(s, 39, 39, 81, 81, kOccupied);
  b.fillRect(s, 40, 40, 80, 80, kFree);
  b.fillRect(s, 39, 58, 39, 62, kUnknown);
  b.fillRect(s, 70, 39, 73, 39, kUnknown);
  b.fillRect(s, 150, 150, 152, 152, kFree);
}

TEST(Frontiers, TargetsSortedByPathLength) {
  Batch b(1);
  twoGapRoom(b, 0);
  const PlanGrid grid{kGrid, b.occupancy(0).data(), b.blocked(0).data()};
  FrontierWorkspace f;
  AStarWorkspace search;
  ASSERT_EQ(findFrontiers(grid, 3, f), 3);
  rankFrontiers(grid, kGrid.index(45, 60), f, search);
  // West gap: 5 cells straight west; north gap: (70, 40) is 25 across and 20 up.
  EXPECT_EQ(f.clusters[0].count, 5);
  EXPECT_EQ(f.clusters[0].target, kGrid.index(40, 60));
  EXPECT_EQ(f.clusters[0].cost, 5 * kStraightCost);
  EXPECT_EQ(f.clusters[1].count, 4);
  EXPECT_EQ(f.clusters[1].target, kGrid.index(70, 40));
  EXPECT_EQ(f.clusters[1].cost, 5 * kStraightCost + 20 * kDiagonalCost);
  EXPECT_EQ(f.clusters[2].count, 8);  // the island's ring, unreachable
  EXPECT_EQ(f.clusters[2].target, -1);
  EXPECT_EQ(f.clusters[2].cost, -1);

  // Nearer the north gap the order flips.
  rankFrontiers(grid, kGrid.index(71, 45), f, search);
  EXPECT_EQ(f.clusters[0].target, kGrid.index(71, 40));
  EXPECT_EQ(f.clusters[0].cost, 5 * kStraightCost);
  EXPECT_EQ(f.clusters[1].target, kGrid.index(40, 58));  // the gap's row nearest row 45
  EXPECT_EQ(f.clusters[1].cost, 18 * kStraightCost + 13 * kDiagonalCost);
}

TEST(SteerToward, TurnsTheShorterWayAndGoesForwardWhenAligned) {
  const float threshold = degToRad(15.0f);
  Pose pose;  // at the origin, facing -Z; -X is to its left
  EXPECT_EQ(steerToward(pose, {-2.0f, -1.0f}, threshold), Action::kTurnLeft);
  EXPECT_EQ(steerToward(pose, {2.0f, -1.0f}, threshold), Action::kTurnRight);
  EXPECT_EQ(steerToward(pose, {0.1f, -3.0f}, threshold), Action::kMoveForward);
  EXPECT_EQ(steerToward(pose, {0.5f, 3.0f}, threshold), Action::kTurnRight);  // behind, right
  EXPECT_EQ(steerToward(pose, {-0.5f, 3.0f}, threshold), Action::kTurnLeft);  // behind, left
  EXPECT_NEAR(headingError(pose, {-1.0f, -1.0f}), degToRad(45.0f), 1e-5f);
  // Facing +X (yaw -90 degrees), a target at +X, +Z is to the right.
  pose.yaw = degToRad(-90.0f);
  EXPECT_EQ(steerToward(pose, {3.0f, 0.2f}, threshold), Action::kMoveForward);
  EXPECT_EQ(steerToward(pose, {3.0f, 3.0f}, threshold), Action::kTurnRight);
  // Wrapping: yaw 350 degrees is -10.
  pose.yaw = degToRad(350.0f);
  EXPECT_NEAR(headingError(pose, {0.0f, -1.0f}), degToRad(10.0f), 1e-5f);
}

TEST(WaypointIndex, FirstCellBeyondTheLookahead) {
  std::vector<int32_t> path;
  for (int32_t c = 128; c < 136; ++c) path.push_back(kGrid.index(c, 128));
  const Vec2f at = cellCentre(kGrid, kOrigin, path[0]);
  // Cell k's centre is 0.125 k m away: the first farther than 0.25 m is k = 3.
  EXPECT_EQ(waypointIndex(kGrid, kOrigin, path, at, 0.25f), 3);
  EXPECT_EQ(waypointIndex(kGrid, kOrigin, path, at, 5.0f), 7);
}

TEST(FbePolicy, SpinsTwelveTurnsFirst) {
  Batch b(1);
  twoGapRoom(b, 0);
  b.pose(0).position = cellPoint(60, 60);
  b.saliency(0)[kGrid.index(60, 50)] = 1.0f;  // even with a salient cell in the map
  for (int i = 0; i < 12; ++i) {
    b.tick();
    EXPECT_EQ(b.action(0), Action::kTurnLeft) << i;
    EXPECT_EQ(b.mode(0), FbeMode::kSpin) << i;
    integrate(b.pose(0), b.action(0));
  }
  b.tick();
  EXPECT_EQ(b.mode(0), FbeMode::kExploit);
}

TEST(FbePolicy, TurnsTowardAFrontierOnItsLeft) {
  Batch b(1);
  twoGapRoom(b, 0);
  b.fillRect(0, 70, 39, 73, 39, kOccupied);  // close the north gap: only the west one remains
  b.inflate(0);
  b.skipSpin(0);
  b.pose(0).position = cellPoint(55, 60);  // facing -Z: the west gap (-X) is on its left
  b.tick();
  EXPECT_EQ(b.mode(0), FbeMode::kExplore);
  EXPECT_EQ(b.action(0), Action::kTurnLeft);
  EXPECT_EQ(kGrid.col(b.table.slot(kFbeGoal, 0)[0]), 40);
  // The stored path runs from the agent's cell to the goal.
  const int32_t n = b.table.slot(kFbePathLength, 0)[0];
  ASSERT_GT(n, 1);
  EXPECT_EQ(b.table.slot(kFbePath, 0)[0], kGrid.index(55, 60));
  EXPECT_EQ(b.table.slot(kFbePath, 0)[static_cast<size_t>(n - 1)], b.table.slot(kFbeGoal, 0)[0]);
  // Facing the gap (yaw +90 looks along -X) it goes forward.
  b.pose(0).yaw = degToRad(90.0f);
  b.tick();
  EXPECT_EQ(b.action(0), Action::kMoveForward);
  // Facing +X and a little -Z, the gap is 150 degrees to the left.
  b.pose(0).yaw = degToRad(-60.0f);
  b.tick();
  EXPECT_EQ(b.action(0), Action::kTurnLeft);
  b.pose(0).yaw = degToRad(170.0f);  // past the gap's heading: turn back right
  b.tick();
  EXPECT_EQ(b.action(0), Action::kTurnRight);
}

// A known, walled open room (columns and rows 60..196) with the agent at the world origin
// (the map's centre) facing -Z; no frontiers.
void openRoom(Batch& b, int32_t s) {
  b.fillRect(s, 59, 59, 197, 197, kOccupied);
  b.fillRect(s, 60, 60, 196, 196, kFree);
}

// Runs the policy with exact integration until STOP (or `limit` ticks); returns the actions.
std::vector<Action> runToStop(Batch& b, int limit) {
  std::vector<Action> actions;
  for (int i = 0; i < limit; ++i) {
    b.tick();
    actions.push_back(b.action(0));
    if (b.action(0) == Action::kStop) break;
    integrate(b.pose(0), b.action(0));
  }
  return actions;
}

TEST(FbePolicy, ExploitWalksToASalientBlobAndStopsFacingIt) {
  for (const float bearing_deg : {0.0f, 50.0f, -120.0f}) {
    SCOPED_TRACE(bearing_deg);
    Batch b(1);
    openRoom(b, 0);
    // A salient 3x3 object 2 m away along the bearing (positive = to the left).
    const Vec3f dir = forwardOf(degToRad(bearing_deg));
    const int32_t peak = worldToCell(kGrid, kOrigin, 2.0f * dir.x, 2.0f * dir.z);
    b.fillRect(0, kGrid.col(peak) - 1, kGrid.row(peak) - 1, kGrid.col(peak) + 1,
               kGrid.row(peak) + 1, kOccupied);
    b.saliency(0)[peak] = 0.9f;
    b.inflate(0);
    b.skipSpin(0);
    const std::vector<Action> actions = runToStop(b, 50);
    ASSERT_EQ(actions.back(), Action::kStop);
    EXPECT_EQ(b.mode(0), FbeMode::kExploit);
    EXPECT_EQ(b.table.slot(kFbeGoal, 0)[0], peak);
    const Vec2f target = cellCentre(kGrid, kOrigin, peak);
    const Vec2f at{b.pose(0).position.x, b.pose(0).position.z};
    // Within reach: 1 m less half a cell diagonal, so that the object itself is within 1 m.
    EXPECT_LE(length(target - at), 1.0f - 0.5f * std::sqrt(2.0f) * kGrid.cell_m);
    EXPECT_GE(length(target - at), 0.5f);  // it stopped as soon as it was near, not on top
    EXPECT_LE(std::abs(headingError(b.pose(0), target)), degToRad(15.0f));
    int forwards = 0;
    for (const Action a : actions) forwards += a == Action::kMoveForward;
    // 2 m to go, 0.91 m to stop short: five 0.25 m steps (six at most with a detour).
    EXPECT_GE(forwards, 5);
    EXPECT_LE(forwards, 6);
    if (bearing_deg == 0.0f) {
      EXPECT_EQ(actions.size(), static_cast<size_t>(forwards + 1));
    }
  }
}

TEST(FbePolicy, ExploitHeadsForTheLineTargetAndRetargetsWhenItIsBlocked) {
  Batch b(1);
  openRoom(b, 0);
  // The salient cell inside a sealed box of walls 3 m ahead (-Z), its inside unknown.
  b.fillRect(0, 120, 90, 136, 106, kOccupied);
  b.fillRect(0, 121, 91, 135, 105, kUnknown);
  const int32_t peak = kGrid.index(128, 98);
  b.saliency(0)[peak] = 0.8f;
  b.inflate(0);
  b.skipSpin(0);
  b.tick();
  EXPECT_EQ(b.mode(0), FbeMode::kExploit);
  EXPECT_EQ(b.action(0), Action::kMoveForward);  // not STOP: out of reach
  // The target: on the line from the peak toward the agent (column 128), the first passable
  // cell, beyond the wall (row 106) and its inflation (row 107).
  EXPECT_EQ(b.table.slot(kFbeTarget, 0)[0], kGrid.index(128, 108));
  EXPECT_EQ(b.table.slot(kFbeTargetKind, 0)[0], static_cast<int32_t>(FbeTarget::kLine));
  EXPECT_EQ(b.table.slot(kFbeTargetPeak, 0)[0], peak);
  EXPECT_EQ(b.fallbacks(0, PolicyFallback::kRetarget), 0);
  // The target turns out occupied: derived again, one cell nearer, and counted.
  b.fillRect(0, 127, 108, 129, 108, kOccupied);
  b.inflate(0);
  b.tick();
  EXPECT_EQ(b.fallbacks(0, PolicyFallback::kRetarget), 1);
  EXPECT_EQ(b.table.slot(kFbeTarget, 0)[0], kGrid.index(128, 110));
  // Kept while it stays passable.
  b.tick();
  EXPECT_EQ(b.fallbacks(0, PolicyFallback::kRetarget), 1);
  EXPECT_EQ(b.table.slot(kFbeTarget, 0)[0], kGrid.index(128, 110));
}

TEST(FbePolicy, ExploitStandingOnItsTargetOutOfReachTakesTheFrontierNearestTheGoal) {
  Batch b(1);
  openRoom(b, 0);
  // The box of the test above, and two gaps to unknown in the room's south wall: one at
  // column 70 (far from the goal), one at column 180 (nearer it).
  b.fillRect(0, 120, 90, 136, 106, kOccupied);
  b.fillRect(0, 121, 91, 135, 105, kUnknown);
  b.fillRect(0, 68, 197, 72, 197, kUnknown);
  b.fillRect(0, 178, 197, 182, 197, kUnknown);
  b.saliency(0)[kGrid.index(128, 98)] = 0.8f;
  b.inflate(0);
  b.skipSpin(0);
  b.pose(0).position = cellPoint(128, 108);  // on the line target, 1.25 m from the peak
  b.tick();
  EXPECT_EQ(b.mode(0), FbeMode::kExploit);
  EXPECT_NE(b.action(0), Action::kStop);
  EXPECT_EQ(b.fallbacks(0, PolicyFallback::kGoalFrontier), 1);
  EXPECT_EQ(b.table.slot(kFbeTargetKind, 0)[0], static_cast<int32_t>(FbeTarget::kFrontier));
  const int32_t frontier = b.table.slot(kFbeTarget, 0)[0];
  EXPECT_EQ(kGrid.row(frontier), 196);
  EXPECT_GE(kGrid.col(frontier), 178);
  EXPECT_LE(kGrid.col(frontier), 182);
  // Kept (and counted once) while it is a frontier.
  b.tick();
  EXPECT_EQ(b.table.slot(kFbeTarget, 0)[0], frontier);
  EXPECT_EQ(b.fallbacks(0, PolicyFallback::kGoalFrontier), 1);
  // Once no frontier is left: a map reset and a spin, never STOP.
  b.fillRect(0, 68, 197, 72, 197, kOccupied);
  b.fillRect(0, 178, 197, 182, 197, kOccupied);
  b.inflate(0);
  b.tick();
  EXPECT_EQ(b.action(0), Action::kTurnLeft);
  EXPECT_EQ(b.mode(0), FbeMode::kSpin);
  EXPECT_EQ(b.fallbacks(0, PolicyFallback::kMapReset), 1);
  EXPECT_EQ(b.table.get(kMapResetRequest)[0], 1);
  EXPECT_EQ(b.table.slot(kFbeTarget, 0)[0], -1);
}

TEST(FbePolicy, ExploitStopsWithinReachOfTheRegionsNearSide) {
  Batch b(1);
  openRoom(b, 0);
  // A salient 2 m x 0.5 m object (a sofa) across the agent's way, its near side 0.8 m ahead
  // and its peak at an end: the near side is within reach, the peak (1.5 m away) is not.
  b.fillRect(0, 120, 118, 136, 121, kOccupied);
  for (int32_t col = 120; col <= 136; ++col)
    for (int32_t row = 118; row <= 121; ++row) b.saliency(0)[kGrid.index(col, row)] = 0.6f;
  b.saliency(0)[kGrid.index(120, 118)] = 0.9f;
  b.inflate(0);
  b.skipSpin(0);
  b.tick();
  EXPECT_EQ(b.mode(0), FbeMode::kExploit);
  EXPECT_EQ(b.action(0), Action::kStop);
}

TEST(FbePolicy, LocalizerFiringEntersExploitBelowTheThreshold) {
  Batch b(1);
  openRoom(b, 0);
  b.saliency(0)[kGrid.index(128, 100)] = 0.2f;  // below FbeConfig::saliency_threshold
  b.inflate(0);
  b.skipSpin(0);
  b.tick();
  EXPECT_NE(b.mode(0), FbeMode::kExploit);  // no frontier: a map reset and a spin
  openRoom(b, 0);
  b.saliency(0)[kGrid.index(128, 100)] = 0.2f;
  b.inflate(0);
  b.skipSpin(0);
  b.table.slot(kLocalizerFired, 0)[0] = 1;
  b.tick();
  EXPECT_EQ(b.mode(0), FbeMode::kExploit);
  EXPECT_EQ(b.action(0), Action::kMoveForward);
  // Once exploiting it stays there after the localizer stops firing.
  b.table.slot(kLocalizerFired, 0)[0] = 0;
  b.tick();
  EXPECT_EQ(b.mode(0), FbeMode::kExploit);
}

TEST(FbePolicy, NoReachableFrontierResetsTheMapAndSpins) {
  Batch b(1);
  openRoom(b, 0);
  b.fillRect(0, 0, 0, 5, 5, kFree);  // a frontier, but out of reach
  b.saliency(0)[kGrid.index(130, 130)] = 0.1f;
  b.inflate(0);
  b.skipSpin(0);
  b.tick();
  EXPECT_EQ(b.action(0), Action::kTurnLeft);
  EXPECT_EQ(b.mode(0), FbeMode::kSpin);
  EXPECT_EQ(b.table.slot(kFbeSpinLeft, 0)[0], 11);
  EXPECT_EQ(b.fallbacks(0, PolicyFallback::kMapReset), 1);
  // The policy only asks: the map is mapping's to clear, before it folds in the next frame.
  EXPECT_EQ(b.table.get(kMapResetRequest)[0], 1);
  EXPECT_EQ(b.occupancy(0)[kGrid.index(130, 130)], kFree);
  EXPECT_EQ(b.saliency(0)[kGrid.index(130, 130)], 0.1f);
  for (int i = 0; i < 11; ++i) {
    b.tick();
    EXPECT_EQ(b.action(0), Action::kTurnLeft);
  }
  EXPECT_EQ(b.table.slot(kFbeSpinLeft, 0)[0], 0);
}

TEST(FbePolicy, AFrontierReachedThatStaysAFrontierIsVisitedAndNoGoalAgain) {
  for (const bool reached : {false, true}) {
    SCOPED_TRACE(reached);
    Batch b(1);
    twoGapRoom(b, 0);
    b.inflate(0);
    b.skipSpin(0);
    b.pose(0).position = cellPoint(44, 60);  // 0.5 m east of the west gap's middle cell
    if (reached) {  // heading there last tick, the gap still unknown beyond
      b.table.slot(kFbeMode, 0)[0] = static_cast<int32_t>(FbeMode::kExplore);
      b.table.slot(kFbeGoal, 0)[0] = kGrid.index(40, 60);
    }
    b.tick();
    EXPECT_EQ(b.mode(0), FbeMode::kExplore);
    const int32_t goal = b.table.slot(kFbeGoal, 0)[0];
    if (!reached) {
      EXPECT_EQ(kGrid.col(goal), 40);  // the west gap's cells just beyond 0.5 m
      EXPECT_EQ(b.table.slot(kFbeVisitedCount, 0)[0], 0);
      continue;
    }
    EXPECT_EQ(b.table.slot(kFbeVisitedCount, 0)[0], 1);
    EXPECT_EQ(b.table.slot(kFbeVisited, 0)[0], kGrid.index(40, 60));
    EXPECT_EQ(kGrid.row(goal), 40);  // the whole west gap is within 2 cells: the north gap
  }
}

TEST(FbePolicy, OffTheMapStops) {
  Batch b(1);
  b.skipSpin(0);
  b.pose(0).position = {40.0f, 0.0f, 0.0f};
  b.tick();
  EXPECT_EQ(b.action(0), Action::kStop);
}

// A closed-loop world on the map's grid: the true occupancy, the goal object's cells and cells
// that do not block the view (glass, a low counter). Each step the map learns the cells in a
// 90-degree view cone (or within 0.3 m) with a clear line of sight: obstacles within sight_m,
// floor within floor_m (depth sees the floor only near); the goal's cells become salient once
// seen. Actions are exact; a forward step into an inflated obstacle does nothing. A map reset
// the policy asks for clears the map before the next frame, as mapping does.
struct GridWorld {
  std::vector<uint8_t> truth = std::vector<uint8_t>(kGrid.cells(), kUnknown);
  std::vector<uint8_t> truth_blocked = std::vector<uint8_t>(kGrid.cells(), 0);
  std::vector<uint8_t> goal = std::vector<uint8_t>(kGrid.cells(), 0);
  std::vector<uint8_t> see_through = std::vector<uint8_t>(kGrid.cells(), 0);
  float sight_m = 3.0f, floor_m = 3.0f;

  void rect(int32_t c0, int32_t r0, int32_t c1, int32_t r1, uint8_t v) {
    for (int32_t r = r0; r <= r1; ++r)
      for (int32_t c = c0; c <= c1; ++c) truth[kGrid.index(c, r)] = v;
  }
  // Floor over columns c0..c1 and rows r0..r1 inside a one-cell wall.
  void room(int32_t c0, int32_t r0, int32_t c1, int32_t r1) {
    rect(c0 - 1, r0 - 1, c1 + 1, r1 + 1, kOccupied);
    rect(c0, r0, c1, r1, kFree);
  }
  void goalRect(int32_t c0, int32_t r0, int32_t c1, int32_t r1) {
    rect(c0, r0, c1, r1, kOccupied);
    for (int32_t r = r0; r <= r1; ++r)
      for (int32_t c = c0; c <= c1; ++c) goal[kGrid.index(c, r)] = 1;
  }
  void seeThroughRect(int32_t c0, int32_t r0, int32_t c1, int32_t r1) {
    rect(c0, r0, c1, r1, kOccupied);
    for (int32_t r = r0; r <= r1; ++r)
      for (int32_t c = c0; c <= c1; ++c) see_through[kGrid.index(c, r)] = 1;
  }
  // Once the world is drawn: the obstacles inflated by one cell, as the agent's radius is.
  void inflate() {
    for (int32_t r = 1; r + 1 < kGrid.size; ++r)
      for (int32_t c = 1; c + 1 < kGrid.size; ++c)
        for (int32_t dr = -1; dr <= 1; ++dr)
          for (int32_t dc = -1; dc <= 1; ++dc)
            if (truth[kGrid.index(c + dc, r + dr)] == kOccupied)
              truth_blocked[kGrid.index(c, r)] = 1;
  }
  // The true distance from a position to the goal's nearest cell centre.
  float goalDistance(Vec2f at) const {
    float best = 1e9f;
    for (int32_t cell = 0; cell < kGrid.cells(); ++cell)
      if (goal[cell]) best = std::min(best, length(cellCentre(kGrid, kOrigin, cell) - at));
    return best;
  }

  bool visible(Vec2f from, int32_t cell) const {
    const Vec2f to = cellCentre(kGrid, kOrigin, cell);
    const float d = length(to - from);
    // Samples half a cell apart: a ray crossing a one-cell wall lands at least one in it.
    const int steps = static_cast<int>(d / (0.5f * kGrid.cell_m)) + 1;
    for (int i = 0; i < steps; ++i) {
      const Vec2f p = from + (to - from) * (static_cast<float>(i) / static_cast<float>(steps));
      const int32_t at = worldToCell(kGrid, kOrigin, p.x, p.y);
      if (at != cell && truth[at] == kOccupied && !see_through[at]) return false;
    }
    return true;
  }

  void reveal(Batch& b, int32_t s) const {
    if (b.table.get(kMapResetRequest)[static_cast<size_t>(s)]) {
      std::fill(b.occupancy(s).begin(), b.occupancy(s).end(), kUnknown);
      std::fill(b.blocked(s).begin(), b.blocked(s).end(), uint64_t{0});
      std::fill(b.saliency(s).begin(), b.saliency(s).end(), 0.0f);
      b.table.get(kMapResetRequest)[static_cast<size_t>(s)] = 0;
    }
    const Pose pose = b.pose(s);
    const Vec2f at{pose.position.x, pose.position.z};
    const int32_t centre = worldToCell(kGrid, kOrigin, at.x, at.y);
    const int32_t reach = static_cast<int32_t>(std::ceil(sight_m / kGrid.cell_m));
    auto occ = b.occupancy(s);
    auto sal = b.saliency(s);
    const int32_t c0 = std::max(1, kGrid.col(centre) - reach - 1);
    const int32_t c1 = std::min(kGrid.size - 2, kGrid.col(centre) + reach + 1);
    const int32_t r0 = std::max(1, kGrid.row(centre) - reach - 1);
    const int32_t r1 = std::min(kGrid.size - 2, kGrid.row(centre) + reach + 1);
    for (int32_t r = r0; r <= r1; ++r)
      for (int32_t c = c0; c <= c1; ++c) {
        const int32_t cell = kGrid.index(c, r);
        const Vec2f p = cellCentre(kGrid, kOrigin, cell);
        const float d = length(p - at);
        if (d > (truth[cell] == kOccupied ? sight_m : floor_m)) continue;
        if (d > 0.3f && std::abs(headingError(pose, p)) > degToRad(45.0f)) continue;
        if (!visible(at, cell)) continue;
        occ[cell] = truth[cell];
        if (goal[cell]) sal[cell] = 1.0f;
      }
    for (int32_t r = r0; r <= r1; ++r)
      for (int32_t c = c0; c <= c1; ++c) {
        uint8_t v = 0;
        for (int32_t dr = -1; dr <= 1; ++dr)
          for (int32_t dc = -1; dc <= 1; ++dc)
            if (occ[kGrid.index(c + dc, r + dr)] == kOccupied) v = 1;
        b.setBlockedTo(s, kGrid.index(c, r), v != 0);
      }
  }

  void act(Pose& pose, Action action) const {
    if (action != Action::kMoveForward) return integrate(pose, action);
    const Vec3f step = forwardOf(pose.yaw) * 0.25f;
    for (int i = 1; i <= 4; ++i) {
      const Vec3f p = pose.position + step * (0.25f * static_cast<float>(i));
      const int32_t cell = worldToCell(kGrid, kOrigin, p.x, p.z);
      if (cell < 0 || truth_blocked[cell]) return;  // bumped: stays put
    }
    pose.position = pose.position + step;
  }
};

// Three 4 m x 4 m rooms in a row along +X (A: columns 80..111, B: 113..144, C: 146..177, rows
// 112..143) behind one-cell walls; the A-B door is at the +Z end (rows 136..141), the B-C door
// at the -Z end (rows 114..119), so no room sees the next but one. The goal object, a 2x2
// block, stands in C at (kGoalCol, kGoalRow).
constexpr int32_t kGoalCol = 170, kGoalRow = 135;
GridWorld threeRooms() {
  GridWorld w;
  w.room(80, 112, 177, 143);
  w.rect(112, 112, 112, 143, kOccupied);
  w.rect(112, 136, 112, 141, kFree);
  w.rect(145, 112, 145, 143, kOccupied);
  w.rect(145, 114, 145, 119, kFree);
  w.goalRect(kGoalCol, kGoalRow, kGoalCol + 1, kGoalRow + 1);
  w.inflate();
  return w;
}

// Runs every slot of the batch until it STOPs or `limit` ticks pass; returns each tick's
// actions (slot-major per tick) and leaves the poses in the batch.
std::vector<int32_t> runWorld(const GridWorld& world, Batch& b, int limit,
                              const std::function<void(int)>& before_tick = {}) {
  const int32_t n = b.table.capacity();
  std::vector<int32_t> log;
  std::vector<int32_t> done(static_cast<size_t>(n), 0);
  for (int t = 0; t < limit; ++t) {
    for (int32_t s = 0; s < n; ++s)
      if (!done[static_cast<size_t>(s)]) world.reveal(b, s);
    if (before_tick) before_tick(t);
    b.tick();
    bool all_done = true;
    for (int32_t s = 0; s < n; ++s) {
      log.push_back(b.table.slot(kAction, s)[0]);
      if (done[static_cast<size_t>(s)]) continue;
      if (b.action(s) == Action::kStop) {
        done[static_cast<size_t>(s)] = 1;
        b.table.slot(kActive, s)[0] = 0;
      } else {
        world.act(b.pose(s), b.action(s));
        all_done = false;
      }
    }
    if (all_done) break;
  }
  return log;
}

TEST(FbeClosedLoop, ExploresTwoRoomsAwayAndStopsAtTheGoal) {
  const GridWorld world = threeRooms();
  Batch b(1);
  b.pose(0).position = cellPoint(90, 120);
  runWorld(world, b, 600);
  ASSERT_EQ(b.action(0), Action::kStop);
  EXPECT_EQ(b.mode(0), FbeMode::kExploit);
  const Vec2f goal = cellCentre(kGrid, kOrigin, kGrid.index(kGoalCol, kGoalRow));
  const Vec2f at{b.pose(0).position.x, b.pose(0).position.z};
  EXPECT_LE(length(goal - at), 1.0f);
  EXPECT_LE(std::abs(headingError(b.pose(0), goal)), degToRad(15.0f));
  EXPECT_GT(worldToCell(kGrid, kOrigin, at.x, at.y) % kGrid.size, 145);  // in room C
}

TEST(FbeClosedLoop, SameActionsWithOneOrTwoThreadsAndAnyBatch) {
  const GridWorld world = threeRooms();
  auto run = [&](int32_t threads, int32_t slots) {
    ThreadLimit limit(threads);
    Batch b(slots);
    const int32_t starts[4][2] = {{90, 120}, {100, 135}, {85, 140}, {120, 125}};
    for (int32_t s = 0; s < slots; ++s) {
      b.pose(s).position = cellPoint(starts[s][0], starts[s][1]);
      b.pose(s).yaw = degToRad(37.0f * static_cast<float>(s));
    }
    return runWorld(world, b, 150);
  };
  const std::vector<int32_t> one = run(1, 4);
  const std::vector<int32_t> two = run(2, 4);
  EXPECT_EQ(one, two);
  // Slot 0 alone acts as it did in the batch of 4.
  const std::vector<int32_t> alone = run(2, 1);
  ASSERT_LE(alone.size(), one.size() / 4 + 1);
  for (size_t t = 0; t < alone.size(); ++t) EXPECT_EQ(alone[t], one[4 * t]) << t;
}

void expectStoppedNearTheGoal(const GridWorld& world, Batch& b) {
  ASSERT_EQ(b.action(0), Action::kStop);
  EXPECT_LE(world.goalDistance({b.pose(0).position.x, b.pose(0).position.z}), 1.0f);
}

// Runs slot 0 to STOP or `limit` ticks; returns how many ticks it took (limit: never stopped).
int runToStopIn(const GridWorld& world, Batch& b, int limit) {
  const std::vector<int32_t> log = runWorld(world, b, limit);
  return static_cast<int>(log.size());
}

TEST(FbeClosedLoop, WalksToAGoalSeenThroughADoorwayOverUnknownFloor) {
  // Room A (columns 80..111) and room B (113..164), rows 112..143, joined by a 1 m door in
  // column 112 (rows 124..131). The goal stands in B 6.9 m from the start in A, seen through
  // the door; the floor is seen only within 1.5 m, so nearly the whole way is unknown floor.
  GridWorld world;
  world.room(80, 112, 164, 143);
  world.rect(112, 112, 112, 143, kOccupied);
  world.rect(112, 124, 112, 131, kFree);
  world.goalRect(150, 127, 151, 128);
  world.sight_m = 7.5f;
  world.floor_m = 1.5f;
  world.inflate();
  Batch b(1);
  b.pose(0).position = cellPoint(95, 128);
  b.pose(0).yaw = degToRad(-90.0f);  // facing +X, the door
  const int ticks = runToStopIn(world, b, 200);
  expectStoppedNearTheGoal(world, b);
  // The opening spin, then about 6 m of walking in 0.25 m steps and a few turns.
  EXPECT_LE(ticks, 12 + 24 + 10);
  EXPECT_EQ(b.fallbacks(0, PolicyFallback::kMapReset), 0);
}

TEST(FbeClosedLoop, GoalBehindACounterTakesTheFrontierNearestIt) {
  // An 8 m x 6 m room (columns 80..143, rows 100..147); a 2 m x 1.5 m counter the sensor sees
  // over (columns 104..119, rows 118..129) with the goal right behind it (rows 131..132). The
  // agent starts north of it facing the counter; the floor is seen within 1.5 m only.
  GridWorld world;
  world.room(80, 100, 143, 147);
  world.seeThroughRect(104, 118, 119, 129);
  world.goalRect(111, 131, 112, 132);
  world.sight_m = 6.0f;
  world.floor_m = 1.5f;
  world.inflate();
  Batch b(1);
  b.pose(0).position = cellPoint(111, 108);
  b.pose(0).yaw = degToRad(180.0f);  // facing +Z
  runToStopIn(world, b, 300);
  expectStoppedNearTheGoal(world, b);
  EXPECT_GT(b.pose(0).position.z, cellPoint(0, 129).z);  // it went round, behind the counter
  EXPECT_GE(b.fallbacks(0, PolicyFallback::kGoalFrontier), 1);
}

TEST(FbeClosedLoop, UnreachableGoalResetsAndSpinsUntilTheStepLimitNeverStopping) {
  // The goal inside a sealed glass box (columns 116..135, rows 116..135) in a closed 6 m room:
  // seen from everywhere, reachable from nowhere, and no cell outside is within 1 m of it.
  GridWorld world;
  world.room(104, 104, 151, 151);
  world.seeThroughRect(116, 116, 135, 135);
  world.rect(117, 117, 134, 134, kFree);
  world.goalRect(125, 125, 126, 126);
  world.sight_m = 6.0f;
  world.inflate();
  Batch b(1);
  b.pose(0).position = cellPoint(110, 110);
  const int ticks = runToStopIn(world, b, 400);
  EXPECT_EQ(ticks, 400);
  EXPECT_NE(b.action(0), Action::kStop);
  EXPECT_GE(b.fallbacks(0, PolicyFallback::kMapReset), 1);
  const Vec2f at{b.pose(0).position.x, b.pose(0).position.z};
  EXPECT_GT(world.goalDistance(at), 1.0f);
}

TEST(FbePolicy, AForwardStepThatDoesNotMoveIsNotRepeated) {
  Batch b(1);
  twoGapRoom(b, 0);
  b.fillRect(0, 70, 39, 73, 39, kOccupied);  // only the west gap remains
  b.inflate(0);
  b.skipSpin(0);
  b.pose(0).position = cellPoint(55, 60);
  b.pose(0).yaw = degToRad(90.0f);  // facing the gap
  b.tick();
  ASSERT_EQ(b.action(0), Action::kMoveForward);
  // An invisible obstacle: forward steps do nothing, turns work.
  bool turned = false;
  for (int i = 0; i < 6 && !turned; ++i) {
    b.tick();
    if (b.action(0) != Action::kMoveForward) turned = true;
    integrate(b.pose(0), b.action(0));
  }
  EXPECT_TRUE(turned);
  const int32_t bumps = b.table.slot(kFbeBumpCount, 0)[0];
  ASSERT_GE(bumps, 2);
  // The first two bumps are the cells one and two cells ahead (-X) of the agent.
  EXPECT_EQ(b.table.slot(kFbeBumps, 0)[0], kGrid.index(54, 60));
  EXPECT_EQ(b.table.slot(kFbeBumps, 0)[1], kGrid.index(53, 60));
  // The path now avoids them.
  const int32_t n = b.table.slot(kFbePathLength, 0)[0];
  ASSERT_GT(n, 1);
  for (int32_t i = 0; i < n; ++i) {
    EXPECT_NE(b.table.slot(kFbePath, 0)[static_cast<size_t>(i)], kGrid.index(54, 60));
    EXPECT_NE(b.table.slot(kFbePath, 0)[static_cast<size_t>(i)], kGrid.index(53, 60));
  }
}

// Three slots: 0 explores the two-gap room (FBE heads for the west gap), 1 exploits a salient
// object 2 m away in an open room, 2 has no reachable frontier (FBE resets its map).
void leaveScene(Batch& b) {
  twoGapRoom(b, 0);
  b.pose(0).position = cellPoint(55, 60);
  openRoom(b, 1);
  const int32_t peak = worldToCell(kGrid, kOrigin, 1.5f, -1.3f);
  b.fillRect(1, kGrid.col(peak) - 1, kGrid.row(peak) - 1, kGrid.col(peak) + 1, kGrid.row(peak) + 1,
             kOccupied);
  b.saliency(1)[peak] = 0.9f;
  openRoom(b, 2);
  b.fillRect(2, 0, 0, 5, 5, kFree);  // a frontier, but out of reach
  for (int32_t s = 0; s < 3; ++s) {
    b.inflate(s);
    b.skipSpin(s);
  }
}

TEST(FbePolicy, LeavingExploreToTheCallerPlansNothingAndExploitsAsBefore) {
  Batch plan(3), leave(3);
  leaveScene(plan);
  leaveScene(leave);
  constexpr int32_t kUntouched = 4242;
  const std::span<int32_t> untouched_path = leave.table.slot(kFbePath, 0);
  std::fill(untouched_path.begin(), untouched_path.end(), kUntouched);

  plan.tick();
  // What the caller is spared: slot 0's frontier path, slot 2's map reset and spin.
  EXPECT_EQ(plan.mode(0), FbeMode::kExplore);
  EXPECT_EQ(kGrid.col(plan.table.slot(kFbeGoal, 0)[0]), 40);
  EXPECT_GT(plan.table.slot(kFbePathLength, 0)[0], 1);
  EXPECT_EQ(plan.mode(2), FbeMode::kSpin);
  EXPECT_EQ(plan.table.get(kMapResetRequest)[2], 1);
  EXPECT_EQ(plan.fallbacks(2, PolicyFallback::kMapReset), 1);

  bool stopped = false;
  for (int t = 0; t < 40 && !stopped; ++t) {
    SCOPED_TRACE(t);
    if (t > 0) plan.tick();
    leave.tick(FbeExplore::kLeave);
    for (const int32_t s : {0, 2}) {
      EXPECT_EQ(leave.mode(s), FbeMode::kExplore);
      EXPECT_EQ(leave.table.slot(kFbeGoal, s)[0], -1);
      EXPECT_EQ(leave.table.slot(kFbePathLength, s)[0], 0);
      EXPECT_EQ(leave.table.slot(kFbeTarget, s)[0], -1);
      EXPECT_EQ(leave.table.slot(kFbeSpinLeft, s)[0], 0);
      EXPECT_EQ(leave.table.slot(kFbeBumpCount, s)[0], 0);
      EXPECT_EQ(leave.table.slot(kFbePrevAction, s)[0], kNoAction);
      EXPECT_EQ(leave.table.get(kMapResetRequest)[static_cast<size_t>(s)], 0);
      EXPECT_EQ(leave.fallbacks(s, PolicyFallback::kMapReset), 0);
      // The caller walks into a wall: a forward step that does not move is no bump of FBE's.
      leave.table.slot(kAction, s)[0] = static_cast<int32_t>(Action::kMoveForward);
    }
    for (const int32_t v : untouched_path) ASSERT_EQ(v, kUntouched);
    // The exploiting slot acts as under kPlan, column by column.
    ASSERT_EQ(leave.mode(1), FbeMode::kExploit);
    ASSERT_EQ(leave.action(1), plan.action(1));
    for (const ColumnKey<int32_t>& key : {kFbeGoal, kFbePathLength, kFbeTarget, kFbeTargetKind,
                                          kFbeBumpCount, kFbeVisitedCount, kFbePrevAction}) {
      EXPECT_EQ(leave.table.slot(key, 1)[0], plan.table.slot(key, 1)[0]) << key.name;
    }
    const int32_t n = plan.table.slot(kFbePathLength, 1)[0];
    for (int32_t i = 0; i < n; ++i)
      EXPECT_EQ(leave.table.slot(kFbePath, 1)[static_cast<size_t>(i)],
                plan.table.slot(kFbePath, 1)[static_cast<size_t>(i)]);
    stopped = plan.action(1) == Action::kStop;
    integrate(plan.pose(1), plan.action(1));
    integrate(leave.pose(1), leave.action(1));
  }
  EXPECT_TRUE(stopped);
}

// The random walk in the exploring slots is the policy stream's, draw by draw, with no path
// planned for it; the exploiting slot acts as FBE alone does.
TEST(RandomExplorer, WalksByItsStreamWithoutFbesPlanning) {
  Batch fbe(3), b(3);
  leaveScene(fbe);
  b.table.add(kPolicyRng);
  for (int32_t s = 0; s < 3; ++s)
    b.table.get(kPolicyRng)[static_cast<size_t>(s)] = Rng(5, s, rng_streams::kPolicy);
  leaveScene(b);
  RandomExplorer explorer(FbeConfig{}, 3);
  std::vector<Rng> streams;
  for (int32_t s = 0; s < 3; ++s) streams.emplace_back(5, s, rng_streams::kPolicy);
  for (int t = 0; t < 10; ++t) {
    SCOPED_TRACE(t);
    EXPECT_EQ(explorer.act(b.table), 3);
    for (const int32_t s : {0, 2}) {
      EXPECT_EQ(b.table.slot(kAction, s)[0], streams[static_cast<size_t>(s)].uniformInt(1, 3));
      EXPECT_EQ(b.table.slot(kFbeGoal, s)[0], -1);
      EXPECT_EQ(b.table.slot(kFbePathLength, s)[0], 0);
      EXPECT_EQ(b.table.get(kMapResetRequest)[static_cast<size_t>(s)], 0);
    }
    fbe.tick();
    EXPECT_EQ(b.mode(1), FbeMode::kExploit);
    EXPECT_EQ(b.action(1), fbe.action(1));
    integrate(b.pose(1), b.action(1));
    integrate(fbe.pose(1), fbe.action(1));
  }
}

// After a forward step the failure check flagged, the walk turns, uniformly left or right, with
// one draw a tick as before; without the flag it walks as its stream says.
TEST(RandomExplorer, TurnsAfterAFailedForwardStep) {
  Batch b(2);
  b.table.add(kPolicyRng);
  b.table.add(kActionFailed);
  b.table.add(kExecutedAction);
  for (int32_t s = 0; s < 2; ++s) {
    b.table.get(kPolicyRng)[static_cast<size_t>(s)] = Rng(9, s, rng_streams::kPolicy);
    b.table.get(kExecutedAction)[static_cast<size_t>(s)] =
        static_cast<int32_t>(Action::kMoveForward);
    b.skipSpin(s);
  }
  b.table.get(kActionFailed)[0] = 1;
  RandomExplorer explorer(FbeConfig{}, 2);
  Rng failed_stream(9, 0, rng_streams::kPolicy), walk_stream(9, 1, rng_streams::kPolicy);
  int32_t lefts = 0, forwards = 0;
  constexpr int32_t kTicks = 2000;
  for (int t = 0; t < kTicks; ++t) {
    explorer.act(b.table);
    const int32_t turn = b.table.get(kAction)[0];
    ASSERT_EQ(turn, failed_stream.uniformInt(2, 3)) << t;
    ASSERT_EQ(b.table.get(kAction)[1], walk_stream.uniformInt(1, 3)) << t;
    lefts += turn == static_cast<int32_t>(Action::kTurnLeft);
    forwards += b.table.get(kAction)[1] == static_cast<int32_t>(Action::kMoveForward);
  }
  EXPECT_NEAR(lefts / static_cast<double>(kTicks), 0.5, 0.05);
  EXPECT_NEAR(forwards / static_cast<double>(kTicks), 1 / 3.0, 0.05);
}

}  // namespace
}  // namespace cow
