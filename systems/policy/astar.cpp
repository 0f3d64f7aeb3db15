#include "systems/policy/astar.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <vector>

#include "engine/error.hpp"

namespace cow {

struct AStarWorkspace::State {
  // [cells] each. A cell's g/f/parent/heap position are valid when seen[cell] == stamp;
  // it is settled (final cost) when settled[cell] == stamp; a goal when goal[cell] == stamp.
  std::vector<int32_t> g, f, parent, heap_pos, heap, trace;
  std::vector<uint32_t> seen, settled, goal, avoid;
  uint32_t stamp = 0;
  int32_t heap_size = 0;

  void nextSearch(int32_t cells) {
    if (g.size() != static_cast<size_t>(cells)) {
      const auto n = static_cast<size_t>(cells);
      for (auto* v : {&g, &f, &parent, &heap_pos, &heap, &trace}) v->assign(n, 0);
      for (auto* v : {&seen, &settled, &goal, &avoid}) v->assign(n, 0u);
      stamp = 0;
    }
    if (++stamp == 0) {  // wrapped: old stamps would look current
      std::fill(seen.begin(), seen.end(), 0u);
      std::fill(settled.begin(), settled.end(), 0u);
      std::fill(goal.begin(), goal.end(), 0u);
      std::fill(avoid.begin(), avoid.end(), 0u);
      stamp = 1;
    }
    heap_size = 0;
  }

  // Heap order: smaller f first, then larger g (deeper, nearer the goal), then lower index.
  bool before(int32_t a, int32_t b) const {
    if (f[a] != f[b]) return f[a] < f[b];
    if (g[a] != g[b]) return g[a] > g[b];
    return a < b;
  }
  void place(int32_t i, int32_t cell) {
    heap[i] = cell;
    heap_pos[cell] = i;
  }
  void siftUp(int32_t i) {
    const int32_t cell = heap[i];
    while (i > 0) {
      const int32_t up = (i - 1) / 2;
      if (!before(cell, heap[up])) break;
      place(i, heap[up]);
      i = up;
    }
    place(i, cell);
  }
  void siftDown(int32_t i) {
    const int32_t cell = heap[i];
    for (;;) {
      int32_t child = 2 * i + 1;
      if (child >= heap_size) break;
      if (child + 1 < heap_size && before(heap[child + 1], heap[child])) ++child;
      if (!before(heap[child], cell)) break;
      place(i, heap[child]);
      i = child;
    }
    place(i, cell);
  }
  void push(int32_t cell) {
    place(heap_size++, cell);
    siftUp(heap_size - 1);
  }
  int32_t pop() {
    const int32_t top = heap[0];
    if (--heap_size > 0) {
      place(0, heap[heap_size]);
      siftDown(0);
    }
    heap_pos[top] = -1;
    return top;
  }
};

AStarWorkspace::AStarWorkspace() : state_(std::make_unique<State>()) {}
AStarWorkspace::~AStarWorkspace() = default;

int32_t AStarWorkspace::settledCost(int32_t cell) const {
  COW_ASSERT(cell >= 0 && static_cast<size_t>(cell) < state_->g.size());
  return state_->settled[cell] == state_->stamp && state_->stamp != 0 ? state_->g[cell] : -1;
}

int32_t worldToCell(const MapGrid& grid, Vec2f origin, float x, float z) {
  const float col = std::floor((x - origin.x) / grid.cell_m);
  const float row = std::floor((z - origin.y) / grid.cell_m);
  const auto size = static_cast<float>(grid.size);
  // NaN fails both comparisons and lands off the grid too.
  if (!(col >= 0 && col < size && row >= 0 && row < size)) return -1;
  return grid.index(static_cast<int32_t>(col), static_cast<int32_t>(row));
}

Vec2f cellCentre(const MapGrid& grid, Vec2f origin, int32_t cell) {
  return {origin.x + (static_cast<float>(grid.col(cell)) + 0.5f) * grid.cell_m,
          origin.y + (static_cast<float>(grid.row(cell)) + 0.5f) * grid.cell_m};
}

namespace {

int32_t octile(int32_t dx, int32_t dy) {
  const int32_t lo = std::min(dx, dy), hi = std::max(dx, dy);
  return kStraightCost * (hi - lo) + kDiagonalCost * lo;
}

// Bounding box of the goals in cells, inclusive; the heuristic is the octile distance to it.
struct Box {
  int32_t col0 = 0, col1 = -1, row0 = 0, row1 = -1;
  int32_t distance(int32_t c, int32_t r) const {
    const int32_t dx = std::max({0, col0 - c, c - col1});
    const int32_t dy = std::max({0, row0 - r, r - row1});
    return octile(dx, dy);
  }
};

// Neighbour offsets: the four straight moves, then the four diagonals.
constexpr int32_t kDx[8] = {1, -1, 0, 0, 1, -1, 1, -1};
constexpr int32_t kDy[8] = {0, 0, 1, -1, 1, 1, -1, -1};

// The search behind planPath (goals marked) and costField (no goals, h = 0, run to exhaustion).
// Returns the goal popped first, or -1.
int32_t search(const PlanGrid& grid, int32_t start, bool with_goals, const Box& box,
               AStarWorkspace::State& s) {
  const MapGrid& layout = grid.layout;
  const bool start_blocked = !grid.passable(start);
  const int32_t start_col = layout.col(start), start_row = layout.row(start);
  auto open = [&](int32_t col, int32_t row) {
    const int32_t cell = layout.index(col, row);
    if (s.avoid[cell] == s.stamp) return false;
    if (grid.passable(cell)) return true;
    return start_blocked && grid.occupancy[cell] == static_cast<uint8_t>(MapCell::kFree) &&
           std::abs(col - start_col) <= kStartEscapeCells &&
           std::abs(row - start_row) <= kStartEscapeCells;
  };

  s.seen[start] = s.stamp;
  s.g[start] = 0;
  s.f[start] = with_goals ? box.distance(start_col, start_row) : 0;
  s.parent[start] = -1;
  s.push(start);
  while (s.heap_size > 0) {
    const int32_t cell = s.pop();
    s.settled[cell] = s.stamp;
    if (with_goals && s.goal[cell] == s.stamp) return cell;
    const int32_t row = layout.row(cell), col = layout.col(cell);
    for (int k = 0; k < 8; ++k) {
      const int32_t nc = col + kDx[k], nr = row + kDy[k];
      if (!layout.contains(nc, nr)) continue;
      if (!open(nc, nr)) continue;
      const bool diagonal = k >= 4;
      if (diagonal && (!open(nc, row) || !open(col, nr))) continue;
      const int32_t next = layout.index(nc, nr);
      if (s.settled[next] == s.stamp) continue;
      const int32_t g = s.g[cell] + (diagonal ? kDiagonalCost : kStraightCost);
      if (s.seen[next] != s.stamp) {
        s.seen[next] = s.stamp;
        s.g[next] = g;
        s.f[next] = g + (with_goals ? box.distance(nc, nr) : 0);
        s.parent[next] = cell;
        s.push(next);
      } else if (g < s.g[next]) {
        s.f[next] += g - s.g[next];
        s.g[next] = g;
        s.parent[next] = cell;
        s.siftUp(s.heap_pos[next]);
      }
    }
  }
  return -1;
}

}  // namespace

int32_t octileCost(const MapGrid& grid, int32_t a, int32_t b) {
  return octile(std::abs(grid.col(a) - grid.col(b)), std::abs(grid.row(a) - grid.row(b)));
}

namespace {

// Marks `avoid` for the search about to run (stamp already advanced).
void markAvoided(std::span<const int32_t> avoid, int32_t cells, AStarWorkspace::State& s) {
  for (const int32_t cell : avoid) {
    COW_ASSERT(cell >= 0 && cell < cells);
    s.avoid[cell] = s.stamp;
  }
}

}  // namespace

PathResult planPath(const PlanGrid& grid, int32_t start, std::span<const int32_t> goals,
                    AStarWorkspace& workspace, std::span<int32_t> path,
                    std::span<const int32_t> avoid) {
  const MapGrid& layout = grid.layout;
  const int32_t cells = layout.cells();
  COW_ASSERT(start >= 0 && start < cells);
  AStarWorkspace::State& s = workspace.state();
  s.nextSearch(cells);
  if (goals.empty()) return {};
  markAvoided(avoid, cells, s);
  Box box{layout.size, -1, layout.size, -1};
  for (const int32_t goal : goals) {
    COW_ASSERT(goal >= 0 && goal < cells);
    s.goal[goal] = s.stamp;
    box.col0 = std::min(box.col0, layout.col(goal));
    box.col1 = std::max(box.col1, layout.col(goal));
    box.row0 = std::min(box.row0, layout.row(goal));
    box.row1 = std::max(box.row1, layout.row(goal));
  }
  const int32_t goal = search(grid, start, true, box, s);
  if (goal < 0) return {};
  return settledPath(workspace, goal, path);
}

PathResult settledPath(AStarWorkspace& workspace, int32_t cell, std::span<int32_t> path) {
  AStarWorkspace::State& s = workspace.state();
  if (workspace.settledCost(cell) < 0) return {};
  // Walk the parents back from the cell, then hand the path out start first.
  int32_t n = 0;
  for (int32_t at = cell; at >= 0; at = s.parent[at]) s.trace[n++] = at;
  std::reverse(s.trace.begin(), s.trace.begin() + n);
  const size_t copied = std::min(path.size(), static_cast<size_t>(n));
  std::copy_n(s.trace.begin(), copied, path.begin());
  PathResult result;
  result.goal = cell;
  result.length = n;
  result.cost = s.g[cell];
  return result;
}

void costField(const PlanGrid& grid, int32_t start, AStarWorkspace& workspace,
               std::span<const int32_t> avoid) {
  const int32_t cells = grid.layout.cells();
  COW_ASSERT(start >= 0 && start < cells);
  AStarWorkspace::State& s = workspace.state();
  s.nextSearch(cells);
  markAvoided(avoid, cells, s);
  search(grid, start, false, Box{}, s);
}

}  // namespace cow
