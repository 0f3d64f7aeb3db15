// A* on a slot's top-down map (components/map.hpp): 8-connected moves over free, not-blocked
// cells, from the agent's cell to the nearest of a set of goal cells. The search runs in a
// workspace allocated once per thread; a call allocates nothing.
#pragma once

#include <cstdint>
#include <memory>
#include <span>

#include "components/map.hpp"
#include "engine/math.hpp"

namespace cow {

// Move costs in thousandths of a cell side (1 and sqrt(2) to 3e-4): integers, so that paths of
// equal length tie exactly and the tie-breaking, not rounding, decides between them.
inline constexpr int32_t kStraightCost = 1000;
inline constexpr int32_t kDiagonalCost = 1414;

// A diagonal move from a blocked start may also cross free-but-blocked cells this close
// (Chebyshev, in cells) to the start, so that an agent whose own cell the c-space inflation
// covers can still step out of it.
inline constexpr int32_t kStartEscapeCells = 2;

// Cells are flat indices (MapGrid::index: row = +Z, column = +X).
// The cell holding world point (x, z), -1 when it is off the grid; origin = kMapOrigin.
int32_t worldToCell(const MapGrid& grid, Vec2f origin, float x, float z);
// World (x, z) of a cell's centre.
Vec2f cellCentre(const MapGrid& grid, Vec2f origin, int32_t cell);

// Cost of the shortest 8-connected path between two cells on an empty grid (the octile
// distance), in kStraightCost units.
int32_t octileCost(const MapGrid& grid, int32_t a, int32_t b);

// Read-only view of one slot's map: occupancy (MapCell, layout.cells()) and blocked (its bits,
// blockedWords(layout)).
struct PlanGrid {
  MapGrid layout;
  const uint8_t* occupancy = nullptr;
  const uint64_t* blocked = nullptr;

  bool passable(int32_t cell) const {
    return occupancy[cell] == static_cast<uint8_t>(MapCell::kFree) && !isBlocked(blocked, cell);
  }
};

struct PathResult {
  int32_t goal = -1;   // the goal cell reached; -1 when no goal is reachable
  int32_t length = 0;  // cells on the path, start and goal included; 0 when none
  int32_t cost = 0;    // kStraightCost units
  bool found() const { return goal >= 0; }
  float metres(float cell_m) const { return static_cast<float>(cost) * (cell_m / kStraightCost); }
};

// Search state for one thread (40 bytes a cell, 2.6 MB at 256 x 256): costs, parents, the binary
// heap (a fixed array of a cell each with each cell's heap position for decrease-key) and
// generation stamps, so that a new search clears nothing. Sized by the first search (and again
// for a grid of another size).
class AStarWorkspace {
 public:
  AStarWorkspace();
  ~AStarWorkspace();
  AStarWorkspace(const AStarWorkspace&) = delete;
  AStarWorkspace& operator=(const AStarWorkspace&) = delete;

  // After the last search: the cell's exact path cost from the start when it was settled
  // (every reachable cell after costField), else -1.
  int32_t settledCost(int32_t cell) const;

  struct State;  // defined in astar.cpp
  State& state() { return *state_; }
  const State& state() const { return *state_; }

 private:
  std::unique_ptr<State> state_;
};

// The shortest path from `start` to the nearest cell of `goals` (any order, repeats allowed)
// over passable cells; `start` itself may be impassable. Diagonal moves do not cut corners
// (both side cells must be passable). Ties in f = g + h go to the larger g, then to the lower
// cell index, so the result depends only on the grid and the goals. The heuristic is the
// octile distance to the goals' bounding box: admissible and consistent for any goal set, and
// exact for a single goal on an open grid. Writes the first min(length, path.size()) cells of
// the path, start first, into `path`. No goal reachable (or none given): result.found() false.
// `avoid`: cells treated as impassable for this search besides the grid's (the start excepted).
PathResult planPath(const PlanGrid& grid, int32_t start, std::span<const int32_t> goals,
                    AStarWorkspace& workspace, std::span<int32_t> path,
                    std::span<const int32_t> avoid = {});

// Dijkstra from `start` over every reachable cell (`avoid` as for planPath); read the costs
// with settledCost() and a path with settledPath().
void costField(const PlanGrid& grid, int32_t start, AStarWorkspace& workspace,
               std::span<const int32_t> avoid = {});

// After a search: the path from its start to `cell`, a cell it settled, written as planPath
// writes it; result.found() false when the search did not settle the cell.
PathResult settledPath(AStarWorkspace& workspace, int32_t cell, std::span<int32_t> path);

}  // namespace cow
