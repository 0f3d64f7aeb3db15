#include "systems/policy/astar.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <vector>

namespace cow {
namespace {

const MapGrid kGrid;  // the default: 256 x 256 cells of 0.125 m

// A hand-made map: every cell free unless set otherwise.
struct Grid {
  std::vector<uint8_t> occupancy =
      std::vector<uint8_t>(kGrid.cells(), static_cast<uint8_t>(MapCell::kFree));
  std::vector<uint64_t> blocked = std::vector<uint64_t>(blockedWords(kGrid), 0);
  PlanGrid view() const { return {kGrid, occupancy.data(), blocked.data()}; }
  void block(int32_t col, int32_t row) { setBlocked(blocked.data(), kGrid.index(col, row)); }
  void wall(int32_t col, int32_t row) {
    occupancy[kGrid.index(col, row)] = static_cast<uint8_t>(MapCell::kOccupied);
  }
};

// Checks that consecutive cells are 8-neighbours, all passable but the start, no corner cut,
// and that the move costs add up to `cost`.
void expectValidPath(const Grid& grid, std::span<const int32_t> path, int32_t cost) {
  ASSERT_FALSE(path.empty());
  int32_t sum = 0;
  for (size_t i = 1; i < path.size(); ++i) {
    const int32_t dx = kGrid.col(path[i]) - kGrid.col(path[i - 1]);
    const int32_t dy = kGrid.row(path[i]) - kGrid.row(path[i - 1]);
    ASSERT_LE(std::abs(dx), 1);
    ASSERT_LE(std::abs(dy), 1);
    ASSERT_FALSE(dx == 0 && dy == 0);
    EXPECT_TRUE(grid.view().passable(path[i])) << "cell " << path[i];
    if (dx != 0 && dy != 0) {
      EXPECT_TRUE(
          grid.view().passable(kGrid.index(kGrid.col(path[i - 1]) + dx, kGrid.row(path[i - 1]))));
      EXPECT_TRUE(
          grid.view().passable(kGrid.index(kGrid.col(path[i - 1]), kGrid.row(path[i - 1]) + dy)));
    }
    sum += (dx != 0 && dy != 0) ? kDiagonalCost : kStraightCost;
  }
  EXPECT_EQ(sum, cost);
}

TEST(AStar, EmptyGridGivesTheOctileDistance) {
  Grid grid;
  AStarWorkspace ws;
  std::vector<int32_t> path(kGrid.cells());
  const int32_t start = kGrid.index(10, 20);
  const int32_t goals[] = {kGrid.index(40, 30)};  // 30 across, 10 down: 10 diagonals, 20 straight
  const PathResult r = planPath(grid.view(), start, goals, ws, path);
  ASSERT_TRUE(r.found());
  EXPECT_EQ(r.goal, goals[0]);
  EXPECT_EQ(r.cost, 20 * kStraightCost + 10 * kDiagonalCost);
  EXPECT_EQ(r.length, 31);  // Chebyshev distance + 1 cells
  EXPECT_NEAR(r.metres(kGrid.cell_m), (20 + 10 * std::sqrt(2.0f)) * kGrid.cell_m, 1e-3f);
  EXPECT_EQ(path[0], start);
  EXPECT_EQ(path[30], goals[0]);
  expectValidPath(grid, std::span<const int32_t>(path.data(), 31), r.cost);
  EXPECT_EQ(r.cost, octileCost(kGrid, start, goals[0]));
}

TEST(AStar, StartOnAGoalIsAOneCellPath) {
  Grid grid;
  AStarWorkspace ws;
  int32_t path[4] = {-1, -1, -1, -1};
  const int32_t start = kGrid.index(5, 5);
  const int32_t goals[] = {kGrid.index(100, 100), start};
  const PathResult r = planPath(grid.view(), start, goals, ws, path);
  EXPECT_EQ(r.goal, start);
  EXPECT_EQ(r.length, 1);
  EXPECT_EQ(r.cost, 0);
  EXPECT_EQ(path[0], start);
}

TEST(AStar, NearestOfSeveralGoals) {
  Grid grid;
  AStarWorkspace ws;
  std::vector<int32_t> path(kGrid.cells());
  const int32_t start = kGrid.index(50, 50);
  const int32_t goals[] = {kGrid.index(80, 50), kGrid.index(50, 42), kGrid.index(20, 20)};
  const PathResult r = planPath(grid.view(), start, goals, ws, path);
  EXPECT_EQ(r.goal, goals[1]);
  EXPECT_EQ(r.cost, 8 * kStraightCost);
}

TEST(AStar, GoesThroughTheGapInAWall) {
  // A wall along column 30 from row 0 to row 200, with a gap at rows 100..102.
  Grid grid;
  for (int32_t row = 0; row <= 200; ++row)
    if (row < 100 || row > 102) grid.wall(30, row);
  AStarWorkspace ws;
  std::vector<int32_t> path(kGrid.cells());
  const int32_t start = kGrid.index(20, 50), goal = kGrid.index(40, 50);
  const int32_t goals[] = {goal};
  const PathResult r = planPath(grid.view(), start, goals, ws, path);
  ASSERT_TRUE(r.found());
  const std::span<const int32_t> cells(path.data(), static_cast<size_t>(r.length));
  expectValidPath(grid, cells, r.cost);
  bool through_gap = false;
  for (const int32_t cell : cells)
    if (kGrid.col(cell) == 30) through_gap = kGrid.row(cell) >= 100 && kGrid.row(cell) <= 102;
  EXPECT_TRUE(through_gap);
  // Optimal: to (29, 100) is 9 across and 50 down (9 diagonals, 41 straight); through the gap
  // at row 100 (2 straight: the wall forbids cutting its corner); then (31, 100) to (40, 50),
  // 9 diagonals and 41 straight again.
  EXPECT_EQ(r.cost, 2 * (41 * kStraightCost + 9 * kDiagonalCost) + 2 * kStraightCost);
}

TEST(AStar, UnreachableGoalGivesNoPath) {
  // The goal inside a closed ring of walls.
  Grid grid;
  for (int32_t i = 0; i <= 10; ++i) {
    grid.wall(60 + i, 60);
    grid.wall(60 + i, 70);
    grid.wall(60, 60 + i);
    grid.wall(70, 60 + i);
  }
  AStarWorkspace ws;
  std::vector<int32_t> path(kGrid.cells(), -7);
  const int32_t goals[] = {kGrid.index(65, 65)};
  const PathResult r = planPath(grid.view(), kGrid.index(10, 10), goals, ws, path);
  EXPECT_FALSE(r.found());
  EXPECT_EQ(r.length, 0);
  EXPECT_EQ(path[0], -7);
  const PathResult none = planPath(grid.view(), kGrid.index(10, 10), {}, ws, path);
  EXPECT_FALSE(none.found());
}

TEST(AStar, AvoidsBlockedCellsButMayLeaveABlockedStart) {
  // Blocked cells form a band across rows 40..44 except columns 0..2; the start is blocked.
  Grid grid;
  for (int32_t row = 40; row <= 44; ++row)
    for (int32_t col = 3; col < kGrid.size; ++col) grid.block(col, row);
  grid.block(50, 30);
  AStarWorkspace ws;
  std::vector<int32_t> path(kGrid.cells());
  const int32_t start = kGrid.index(50, 30), goal = kGrid.index(50, 60);
  const int32_t goals[] = {goal};
  const PathResult r = planPath(grid.view(), start, goals, ws, path);
  ASSERT_TRUE(r.found());
  const std::span<const int32_t> cells(path.data(), static_cast<size_t>(r.length));
  for (size_t i = 1; i < cells.size(); ++i) EXPECT_FALSE(isBlocked(grid.blocked.data(), cells[i]));
  // Around the band's end at column 2: much longer than the 30 cells straight through.
  EXPECT_GT(r.cost, 60 * kStraightCost);
  expectValidPath(grid, cells, r.cost);
}

TEST(AStar, CostFieldMatchesOctileOnOpenGrid) {
  Grid grid;
  grid.occupancy[kGrid.index(0, 0)] = static_cast<uint8_t>(MapCell::kUnknown);
  AStarWorkspace ws;
  const int32_t start = kGrid.index(128, 128);
  costField(grid.view(), start, ws);
  for (const int32_t cell : {kGrid.index(128, 128), kGrid.index(200, 3), kGrid.index(255, 255),
                             kGrid.index(1, 0), kGrid.index(0, 1)})
    EXPECT_EQ(ws.settledCost(cell), octileCost(kGrid, start, cell)) << cell;
  EXPECT_EQ(ws.settledCost(kGrid.index(0, 0)), -1);  // unknown is not passable
}

TEST(AStar, RepeatedSearchesGiveTheSamePath) {
  Grid grid;
  for (int32_t row = 10; row < 90; ++row) grid.wall(50, row);
  AStarWorkspace ws;
  std::vector<int32_t> a(kGrid.cells()), b(kGrid.cells());
  const int32_t goals[] = {kGrid.index(70, 40), kGrid.index(70, 60)};
  const PathResult ra = planPath(grid.view(), kGrid.index(30, 50), goals, ws, a);
  // Another search in between must leave no trace.
  const int32_t other[] = {kGrid.index(0, 0)};
  planPath(grid.view(), kGrid.index(200, 200), other, ws, b);
  const PathResult rb = planPath(grid.view(), kGrid.index(30, 50), goals, ws, b);
  ASSERT_EQ(ra.length, rb.length);
  EXPECT_EQ(ra.cost, rb.cost);
  for (int32_t i = 0; i < ra.length; ++i) EXPECT_EQ(a[i], b[i]);
}

TEST(AStar, WorldCellConversions) {
  const Vec2f origin{-16.0f, -16.0f};
  EXPECT_EQ(worldToCell(kGrid, origin, -16.0f, -16.0f), kGrid.index(0, 0));
  EXPECT_EQ(worldToCell(kGrid, origin, 0.01f, 0.13f), kGrid.index(128, 129));
  EXPECT_EQ(worldToCell(kGrid, origin, 16.0f, 0.0f), -1);
  EXPECT_EQ(worldToCell(kGrid, origin, -16.01f, 0.0f), -1);
  EXPECT_EQ(worldToCell(kGrid, origin, NAN, 0.0f), -1);
  const Vec2f c = cellCentre(kGrid, origin, kGrid.index(128, 129));
  EXPECT_FLOAT_EQ(c.x, 0.0625f);
  EXPECT_FLOAT_EQ(c.y, 0.1875f);
}

}  // namespace
}  // namespace cow
