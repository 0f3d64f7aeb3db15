#include "systems/policy/fbe.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <functional>
#include <vector>

#include "components/episode.hpp"
#include "components/map.hpp"
#include "components/odometry.hpp"
#include "components/saliency.hpp"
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
    table.add(kMapBlocked, {kGrid.size, kGrid.size});
    table.add(kMapSaliency, {kGrid.size, kGrid.size});
    table.add(kMapResetRequest);
    table.add(kLocalizerFired);
    table.add(kAction);
    addFbeColumns(table);
    for (int32_t s = 0; s < capacity; ++s) {
      active[static_cast<size_t>(s)] = 1;
      origin[static_cast<size_t>(s)] = kOrigin;
      resetFbe(table, s);
    }
  }
  std::span<uint8_t> occupancy(int32_t s) { return table.slot(kMapOccupancy, s); }
  std::span<uint8_t> blocked(int32_t s) { return table.slot(kMapBlocked, s); }
  std::span<float> saliency(int32_t s) { return table.slot(kMapSaliency, s); }
  Pose& pose(int32_t s) { return table.slot(kEstimatedPose, s)[0]; }
  Action action(int32_t s) { return static_cast<Action>(table.slot(kAction, s)[0]); }
  FbeMode mode(int32_t s) { return static_cast<FbeMode>(table.slot(kFbeMode, s)[0]); }
  void skipSpin(int32_t s) { table.slot(kFbeSpinLeft, s)[0] = 0; }
  void fillRect(int32_t s, int32_t col0, int32_t row0, int32_t col1, int32_t row1, uint8_t v) {
    for (int32_t r = row0; r <= row1; ++r)
      for (int32_t c = col0; c <= col1; ++c) occupancy(s)[kGrid.index(c, r)] = v;
  }
  // Blocked = occupied dilated by one cell (the 0.18 m agent radius at 0.125 m cells).
  void inflate(int32_t s) {
    auto occ = occupancy(s);
    auto blk = blocked(s);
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
        blk[kGrid.index(c, r)] = b;
      }
  }
  void tick() { fbePolicySystem(FbeConfig{}, scratch, table); }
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
    EXPECT_LE(length(target - at), 1.0f);
    EXPECT_GE(length(target - at), 0.5f);  // it stopped as soon as it was near, not on top
    EXPECT_LE(std::abs(headingError(b.pose(0), target)), degToRad(15.0f));
    int forwards = 0;
    for (const Action a : actions) forwards += a == Action::kMoveForward;
    // 2 m to go, 1 m to stop short: four 0.25 m steps (five at most with a detour).
    EXPECT_GE(forwards, 4);
    EXPECT_LE(forwards, 5);
    if (bearing_deg == 0.0f) {
      EXPECT_EQ(actions.size(), static_cast<size_t>(forwards + 1));
    }
  }
}

TEST(FbePolicy, ExploitStopsAtOnceWhenTheBlobIsUnreachable) {
  Batch b(1);
  openRoom(b, 0);
  // The salient cell inside a sealed box of walls 3 m ahead (its inside unknown).
  b.fillRect(0, 120, 90, 136, 106, kOccupied);
  b.fillRect(0, 121, 91, 135, 105, kUnknown);
  b.saliency(0)[kGrid.index(128, 98)] = 0.8f;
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
  EXPECT_EQ(b.table.slot(kFbeMapResets, 0)[0], 1);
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

TEST(FbePolicy, OffTheMapStops) {
  Batch b(1);
  b.skipSpin(0);
  b.pose(0).position = {40.0f, 0.0f, 0.0f};
  b.tick();
  EXPECT_EQ(b.action(0), Action::kStop);
}

// A closed-loop world: three 4 m x 4 m rooms in a row along +X (A: columns 80..111, B: 113..144,
// C: 146..177, rows 112..143) behind one-cell walls; the A-B door is at the +Z end (rows
// 136..141), the B-C door at the -Z end (rows 114..119), so no room sees the next but one. The
// goal object, a 2x2 block, stands in C. Each step the map learns every cell within 3 m in a
// 90-degree view cone (or within 0.3 m) with a clear line of sight; the object's cells become
// salient once seen. Actions are exact; a forward step into an inflated wall does nothing.
struct ThreeRooms {
  std::vector<uint8_t> truth = std::vector<uint8_t>(kGrid.cells(), kUnknown);
  std::vector<uint8_t> truth_blocked = std::vector<uint8_t>(kGrid.cells(), 0);
  static constexpr int32_t kGoalCol = 170, kGoalRow = 135;

  ThreeRooms() {
    auto rect = [&](int32_t c0, int32_t r0, int32_t c1, int32_t r1, uint8_t v) {
      for (int32_t r = r0; r <= r1; ++r)
        for (int32_t c = c0; c <= c1; ++c) truth[kGrid.index(c, r)] = v;
    };
    rect(79, 111, 178, 144, kOccupied);
    rect(80, 112, 177, 143, kFree);
    rect(112, 112, 112, 143, kOccupied);
    rect(112, 136, 112, 141, kFree);
    rect(145, 112, 145, 143, kOccupied);
    rect(145, 114, 145, 119, kFree);
    rect(kGoalCol, kGoalRow, kGoalCol + 1, kGoalRow + 1, kOccupied);
    for (int32_t r = 1; r + 1 < kGrid.size; ++r)
      for (int32_t c = 1; c + 1 < kGrid.size; ++c)
        for (int32_t dr = -1; dr <= 1; ++dr)
          for (int32_t dc = -1; dc <= 1; ++dc)
            if (truth[kGrid.index(c + dc, r + dr)] == kOccupied)
              truth_blocked[kGrid.index(c, r)] = 1;
  }
  static bool isGoal(int32_t cell) {
    return kGrid.col(cell) >= kGoalCol && kGrid.col(cell) <= kGoalCol + 1 &&
           kGrid.row(cell) >= kGoalRow && kGrid.row(cell) <= kGoalRow + 1;
  }

  bool visible(Vec2f from, int32_t cell) const {
    const Vec2f to = cellCentre(kGrid, kOrigin, cell);
    const float d = length(to - from);
    // Samples half a cell apart: a ray crossing a one-cell wall lands at least one in it.
    const int steps = static_cast<int>(d / (0.5f * kGrid.cell_m)) + 1;
    for (int i = 0; i < steps; ++i) {
      const Vec2f p = from + (to - from) * (static_cast<float>(i) / static_cast<float>(steps));
      const int32_t at = worldToCell(kGrid, kOrigin, p.x, p.y);
      if (at != cell && truth[at] == kOccupied) return false;
    }
    return true;
  }

  void reveal(Batch& b, int32_t s) const {
    const Pose pose = b.pose(s);
    const Vec2f at{pose.position.x, pose.position.z};
    const int32_t centre = worldToCell(kGrid, kOrigin, at.x, at.y);
    const int32_t reach = 25;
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
        if (d > 3.0f) continue;
        if (d > 0.3f && std::abs(headingError(pose, p)) > degToRad(45.0f)) continue;
        if (!visible(at, cell)) continue;
        occ[cell] = truth[cell];
        if (isGoal(cell)) sal[cell] = 1.0f;
      }
    auto blk = b.blocked(s);
    for (int32_t r = r0; r <= r1; ++r)
      for (int32_t c = c0; c <= c1; ++c) {
        uint8_t v = 0;
        for (int32_t dr = -1; dr <= 1; ++dr)
          for (int32_t dc = -1; dc <= 1; ++dc)
            if (occ[kGrid.index(c + dc, r + dr)] == kOccupied) v = 1;
        blk[kGrid.index(c, r)] = v;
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

// Runs every slot of the batch until it STOPs or `limit` ticks pass; returns each tick's
// actions (slot-major per tick) and leaves the poses in the batch.
std::vector<int32_t> runThreeRooms(const ThreeRooms& world, Batch& b, int limit,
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
  const ThreeRooms world;
  Batch b(1);
  b.pose(0).position = cellPoint(90, 120);
  runThreeRooms(world, b, 600);
  ASSERT_EQ(b.action(0), Action::kStop);
  EXPECT_EQ(b.mode(0), FbeMode::kExploit);
  const Vec2f goal =
      cellCentre(kGrid, kOrigin, kGrid.index(ThreeRooms::kGoalCol, ThreeRooms::kGoalRow));
  const Vec2f at{b.pose(0).position.x, b.pose(0).position.z};
  EXPECT_LE(length(goal - at), 1.0f);
  EXPECT_LE(std::abs(headingError(b.pose(0), goal)), degToRad(15.0f));
  EXPECT_GT(worldToCell(kGrid, kOrigin, at.x, at.y) % kGrid.size, 145);  // in room C
}

TEST(FbeClosedLoop, SameActionsWithOneOrTwoThreadsAndAnyBatch) {
  const ThreeRooms world;
  auto run = [&](int32_t threads, int32_t slots) {
    ThreadLimit limit(threads);
    Batch b(slots);
    const int32_t starts[4][2] = {{90, 120}, {100, 135}, {85, 140}, {120, 125}};
    for (int32_t s = 0; s < slots; ++s) {
      b.pose(s).position = cellPoint(starts[s][0], starts[s][1]);
      b.pose(s).yaw = degToRad(37.0f * static_cast<float>(s));
    }
    return runThreeRooms(world, b, 150);
  };
  const std::vector<int32_t> one = run(1, 4);
  const std::vector<int32_t> two = run(2, 4);
  EXPECT_EQ(one, two);
  // Slot 0 alone acts as it did in the batch of 4.
  const std::vector<int32_t> alone = run(2, 1);
  ASSERT_LE(alone.size(), one.size() / 4 + 1);
  for (size_t t = 0; t < alone.size(); ++t) EXPECT_EQ(alone[t], one[4 * t]) << t;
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

}  // namespace
}  // namespace cow
