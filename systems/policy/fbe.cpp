#include "systems/policy/fbe.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <numbers>

#include "components/actuation.hpp"
#include "components/episode.hpp"
#include "components/map.hpp"
#include "components/metrics.hpp"
#include "components/odometry.hpp"
#include "components/saliency.hpp"
#include "engine/error.hpp"
#include "engine/trace.hpp"

namespace cow {

bool isFrontierCell(const PlanGrid& grid, int32_t cell) {
  constexpr uint8_t kUnknown = static_cast<uint8_t>(MapCell::kUnknown);
  const MapGrid& layout = grid.layout;
  if (grid.occupancy[cell] != static_cast<uint8_t>(MapCell::kFree)) return false;
  const int32_t col = layout.col(cell), row = layout.row(cell);
  return (col > 0 && grid.occupancy[cell - 1] == kUnknown) ||
         (col + 1 < layout.size && grid.occupancy[cell + 1] == kUnknown) ||
         (row > 0 && grid.occupancy[cell - layout.size] == kUnknown) ||
         (row + 1 < layout.size && grid.occupancy[cell + layout.size] == kUnknown);
}

int32_t findFrontiers(const PlanGrid& grid, int32_t min_cells, FrontierWorkspace& frontiers) {
  constexpr uint8_t kFree = static_cast<uint8_t>(MapCell::kFree);
  const MapGrid& layout = grid.layout;
  const int32_t size = layout.size, total = layout.cells();
  if (frontiers.mark.size() != static_cast<size_t>(total)) {
    const auto n = static_cast<size_t>(total);
    frontiers.cells.resize(n);
    frontiers.clusters.resize(n);
    frontiers.mark.resize(n);
    frontiers.queue.resize(n);
  }
  // mark: 0 = not a frontier, 1 = a frontier not yet in a cluster, 2 = in one.
  uint8_t* mark = frontiers.mark.data();
  std::memset(mark, 0, static_cast<size_t>(total));
  for (int32_t row = 0; row < size; ++row) {
    const uint8_t* occ = grid.occupancy + row * size;
    // Most rows of a young map hold no free cell at all: skip them in one vector pass.
    bool any_free = false;
    for (int32_t col = 0; col < size; ++col) any_free |= occ[col] == kFree;
    if (!any_free) continue;
    uint8_t* m = mark + row * size;
    for (int32_t col = 0; col < size; ++col) m[col] = isFrontierCell(grid, row * size + col);
  }

  int32_t cell_count = 0, cluster_count = 0;
  int32_t* cells = frontiers.cells.data();
  int32_t* queue = frontiers.queue.data();
  for (int32_t seed = 0; seed < total; ++seed) {
    if (mark[seed] != 1) continue;
    const int32_t first = cell_count;
    int32_t head = 0, tail = 0;
    queue[tail++] = seed;
    mark[seed] = 2;
    while (head < tail) {
      const int32_t cell = queue[head++];
      cells[cell_count++] = cell;
      const int32_t col = layout.col(cell), row = layout.row(cell);
      for (int32_t dy = -1; dy <= 1; ++dy) {
        for (int32_t dx = -1; dx <= 1; ++dx) {
          const int32_t nc = col + dx, nr = row + dy;
          if (!layout.contains(nc, nr)) continue;
          const int32_t next = layout.index(nc, nr);
          if (mark[next] != 1) continue;
          mark[next] = 2;
          queue[tail++] = next;
        }
      }
    }
    const int32_t count = cell_count - first;
    if (count < min_cells) {
      cell_count = first;  // too small: forget its cells (they stay marked)
      continue;
    }
    std::sort(cells + first, cells + cell_count);
    float sum_col = 0, sum_row = 0;
    for (int32_t i = first; i < cell_count; ++i) {
      sum_col += static_cast<float>(layout.col(cells[i]));
      sum_row += static_cast<float>(layout.row(cells[i]));
    }
    FrontierCluster& c = frontiers.clusters[static_cast<size_t>(cluster_count++)];
    c.first = first;
    c.count = count;
    c.centroid = {sum_col / static_cast<float>(count), sum_row / static_cast<float>(count)};
    c.target = -1;
    c.cost = -1;
  }
  frontiers.cluster_count = cluster_count;
  return cluster_count;
}

void rankFrontiers(const PlanGrid& grid, int32_t start, FrontierWorkspace& frontiers,
                   AStarWorkspace& search) {
  costField(grid, start, search);
  auto begin = frontiers.clusters.begin();
  auto end = begin + frontiers.cluster_count;
  for (auto it = begin; it != end; ++it) {
    it->target = -1;
    it->cost = -1;
    for (int32_t i = it->first; i < it->first + it->count; ++i) {
      const int32_t cell = frontiers.cells[static_cast<size_t>(i)];
      const int32_t cost = search.settledCost(cell);
      if (cost >= 0 && (it->cost < 0 || cost < it->cost)) {
        it->cost = cost;
        it->target = cell;
      }
    }
  }
  const int32_t* cells = frontiers.cells.data();
  std::sort(begin, end, [cells](const FrontierCluster& a, const FrontierCluster& b) {
    if ((a.cost < 0) != (b.cost < 0)) return b.cost < 0;
    if (a.cost != b.cost) return a.cost < b.cost;
    return cells[a.first] < cells[b.first];
  });
}

float headingError(const Pose& pose, Vec2f target) {
  const float dx = target.x - pose.position.x, dz = target.y - pose.position.z;
  // forwardOf(yaw) = (-sin yaw, -cos yaw) in (x, z), so the yaw that faces (dx, dz) is:
  const float desired = std::atan2(-dx, -dz);
  float error = std::remainder(desired - pose.yaw, 2.0f * kPi);
  if (error <= -kPi) error += 2.0f * kPi;
  return error;
}

Action steerToward(const Pose& pose, Vec2f target, float turn_threshold_rad) {
  const float error = headingError(pose, target);
  if (error > turn_threshold_rad) return Action::kTurnLeft;
  if (error < -turn_threshold_rad) return Action::kTurnRight;
  return Action::kMoveForward;
}

int32_t waypointIndex(const MapGrid& grid, Vec2f origin, std::span<const int32_t> path,
                      Vec2f position, float lookahead_m) {
  COW_ASSERT(!path.empty());
  for (size_t i = 0; i < path.size(); ++i)
    if (length(cellCentre(grid, origin, path[i]) - position) > lookahead_m)
      return static_cast<int32_t>(i);
  return static_cast<int32_t>(path.size()) - 1;
}

namespace {

struct Workspace {
  AStarWorkspace search;
  FrontierWorkspace frontiers;
  std::vector<int32_t> goals;  // a cell each, sized with the grid
};

// The columns the policy touches, looked up once per tick.
struct Columns {
  std::span<const Pose> pose;
  std::span<const Vec2f> origin;
  std::span<const uint8_t> occupancy;
  std::span<const uint64_t> blocked;
  std::span<const float> saliency;
  std::span<const int32_t> fired;   // empty: the localizer never fires
  std::span<const int32_t> failed;  // empty: no failure check runs
  std::span<int32_t> action, mode, spin_left, goal, path, path_length, reset_requests;
  std::span<int32_t> target, target_kind, target_peak;
  std::span<int32_t> fallbacks;  // empty: not counted
  std::span<int32_t> bumps, bump_count, visited, visited_count, prev_action;
  std::span<Pose> prev_pose;
};

}  // namespace

struct FbeScratch::Impl {
  std::vector<int32_t> active;
  std::vector<std::unique_ptr<Workspace>> workspaces;  // by TBB thread index in the arena
};

FbeScratch::FbeScratch(int32_t capacity) : impl_(std::make_unique<Impl>()) {
  COW_ASSERT(capacity >= 0);
  impl_->active.resize(static_cast<size_t>(capacity));
  const int threads = tbb::this_task_arena::max_concurrency();
  for (int i = 0; i < threads; ++i) impl_->workspaces.push_back(std::make_unique<Workspace>());
}

FbeScratch::~FbeScratch() = default;

void addFbeColumns(Table& table) {
  table.add(kFbeMode);
  table.add(kFbeSpinLeft);
  table.add(kFbeGoal);
  table.add(kFbePath, {kFbePathCapacity});
  table.add(kFbePathLength);
  table.add(kFbeTarget);
  table.add(kFbeTargetKind);
  table.add(kFbeTargetPeak);
  table.add(kFbeBumps, {kFbeBumpCapacity});
  table.add(kFbeBumpCount);
  table.add(kFbeVisited, {kFbeVisitedCapacity});
  table.add(kFbeVisitedCount);
  table.add(kFbePrevPose);
  table.add(kFbePrevAction);
}

void resetFbe(Table& table, int32_t slot, const FbeConfig& config) {
  table.slot(kFbeMode, slot)[0] = static_cast<int32_t>(FbeMode::kSpin);
  table.slot(kFbeSpinLeft, slot)[0] = std::max(config.spin_turns, 0);
  table.slot(kFbeGoal, slot)[0] = -1;
  table.slot(kFbePathLength, slot)[0] = 0;
  table.slot(kFbeTarget, slot)[0] = -1;
  table.slot(kFbeTargetKind, slot)[0] = static_cast<int32_t>(FbeTarget::kNone);
  table.slot(kFbeTargetPeak, slot)[0] = -1;
  table.slot(kFbeBumpCount, slot)[0] = 0;
  table.slot(kFbeVisitedCount, slot)[0] = 0;
  table.slot(kFbePrevAction, slot)[0] = -1;
}

namespace {

// The first cell of the largest saliency, in index order. Saliency is >= 0, and the bits of
// non-negative floats order as the floats do, so the max is an integer max (vectorised), and
// only a few cells are compared as floats; negative (bad) values never win over 0.
int32_t saliencyPeak(const float* saliency, int32_t cells) {
  int32_t best = 0;
  for (int32_t i = 0; i < cells; ++i) best = std::max(best, std::bit_cast<int32_t>(saliency[i]));
  for (int32_t i = 0; i < cells; ++i)
    if (std::bit_cast<int32_t>(saliency[i]) == best) return i;
  return 0;
}

// Stores `result`'s path (already written into the slot's path cells) and steers along it;
// toward `fallback` when the path is the agent's own cell only.
Action followPath(const FbeConfig& config, const PathResult& result, std::span<int32_t> path,
                  int32_t& path_length, const Pose& pose, Vec2f origin, Vec2f fallback,
                  bool bumped) {
  path_length = std::min(result.length, kFbePathCapacity);
  const Vec2f position{pose.position.x, pose.position.z};
  // After a bump: the next cell beyond the agent's own (whose centre is within half a
  // diagonal), following the corner-respecting grid path instead of cutting across.
  const MapGrid& grid = config.grid;
  const float lookahead = bumped ? 0.75f * grid.cell_m : config.lookahead_m;
  Vec2f target = fallback;
  if (path_length > 1) {
    const auto stored = path.first(static_cast<size_t>(path_length));
    const int32_t waypoint = waypointIndex(grid, origin, stored, position, lookahead);
    target = cellCentre(grid, origin, stored[static_cast<size_t>(waypoint)]);
  }
  return steerToward(pose, target, degToRad(config.turn_threshold_deg));
}

bool contains(std::span<const int32_t> cells, int32_t cell) {
  return std::find(cells.begin(), cells.end(), cell) != cells.end();
}

// The goal region: the cells within region_radius_m of the peak whose saliency is at least
// region_fraction of the peak's. Returns its cell nearest `position` (ties: the lower index),
// so that a large object is reached at its near side, not at wherever its peak lies.
int32_t nearestRegionCell(const FbeConfig& config, const float* saliency, int32_t peak,
                          Vec2f origin, Vec2f position) {
  const MapGrid& layout = config.grid;
  const Vec2f peak_xz = cellCentre(layout, origin, peak);
  const float floor_value = config.region_fraction * saliency[peak];
  const int32_t reach = static_cast<int32_t>(std::ceil(config.region_radius_m / layout.cell_m));
  const int32_t pc = layout.col(peak), pr = layout.row(peak), last = layout.size - 1;
  int32_t best = peak;
  float best_distance = length(peak_xz - position);
  for (int32_t row = std::max(0, pr - reach); row <= std::min(last, pr + reach); ++row) {
    for (int32_t col = std::max(0, pc - reach); col <= std::min(last, pc + reach); ++col) {
      const int32_t cell = layout.index(col, row);
      if (!(saliency[cell] >= floor_value)) continue;
      const Vec2f xz = cellCentre(layout, origin, cell);
      if (length(xz - peak_xz) > config.region_radius_m) continue;
      const float d = length(xz - position);
      if (d < best_distance || (d == best_distance && cell < best)) {
        best = cell;
        best_distance = d;
      }
    }
  }
  return best;
}

// CoW's region-of-interest target: walking the segment from `from` toward `to` (world x, z)
// every half cell, the first passable cell not in `avoid`; -1 when there is none.
int32_t lineTarget(const PlanGrid& grid, Vec2f origin, Vec2f from, Vec2f to,
                   std::span<const int32_t> avoid) {
  const float span = length(to - from);
  const int32_t samples = static_cast<int32_t>(std::ceil(span / (0.5f * grid.layout.cell_m))) + 1;
  int32_t previous = -1;
  for (int32_t i = 0; i <= samples; ++i) {
    const float t = static_cast<float>(i) / static_cast<float>(samples);
    const Vec2f p = from + (to - from) * t;
    const int32_t cell = worldToCell(grid.layout, origin, p.x, p.y);
    if (cell < 0 || cell == previous) continue;
    previous = cell;
    if (grid.passable(cell) && !contains(avoid, cell)) return cell;
  }
  return -1;
}

// What a frontier goal must avoid besides the grid's obstacles.
struct FrontierExclusions {
  std::span<const int32_t> avoid;    // bumped cells
  std::span<const int32_t> visited;  // visited frontiers: no goal within 2 cells of one
};

// A cell explore and the goal-frontier fallback may head for: passable, not avoided, not near a
// visited frontier, and farther than min_frontier_distance_m from the agent (a frontier at its
// feet reveals nothing).
bool frontierCandidate(const FbeConfig& config, const PlanGrid& grid, Vec2f origin, Vec2f position,
                       const FrontierExclusions& excluded, int32_t cell) {
  if (!grid.passable(cell) || contains(excluded.avoid, cell)) return false;
  const MapGrid& layout = config.grid;
  for (const int32_t v : excluded.visited)
    if (std::abs(layout.col(v) - layout.col(cell)) <= 2 &&
        std::abs(layout.row(v) - layout.row(cell)) <= 2)
      return false;
  return length(cellCentre(layout, origin, cell) - position) > config.min_frontier_distance_m;
}

// The reachable frontier cell (of clusters of at least min_frontier_cells, a frontier
// candidate) nearest `toward` in a straight line, ties to the shorter path, then the lower
// index; -1 when none. Leaves the cost field from `start` in ws.search for settledPath.
int32_t frontierNearest(const FbeConfig& config, const PlanGrid& grid, int32_t start, Vec2f origin,
                        Vec2f position, Vec2f toward, const FrontierExclusions& excluded,
                        Workspace& ws) {
  const int32_t clusters = findFrontiers(grid, config.min_frontier_cells, ws.frontiers);
  costField(grid, start, ws.search, excluded.avoid);
  int32_t best = -1, best_cost = 0;
  float best_distance = 0;
  for (int32_t k = 0; k < clusters; ++k) {
    const FrontierCluster& cluster = ws.frontiers.clusters[static_cast<size_t>(k)];
    for (int32_t i = cluster.first; i < cluster.first + cluster.count; ++i) {
      const int32_t cell = ws.frontiers.cells[static_cast<size_t>(i)];
      const int32_t cost = ws.search.settledCost(cell);
      if (cost < 0 || !frontierCandidate(config, grid, origin, position, excluded, cell)) continue;
      const float d = length(cellCentre(config.grid, origin, cell) - toward);
      if (best < 0 || d < best_distance || (d == best_distance && cost < best_cost) ||
          (d == best_distance && cost == best_cost && cell < best)) {
        best = cell;
        best_cost = cost;
        best_distance = d;
      }
    }
  }
  return best;
}

void policySlot(const FbeConfig& config, FbeExplore explore, Workspace& ws, const Columns& c,
                int32_t slot) {
  const MapGrid& layout = config.grid;
  const size_t s = static_cast<size_t>(slot);
  const size_t map_offset = s * static_cast<size_t>(layout.cells());
  int32_t& mode = c.mode[s];
  int32_t& spin_left = c.spin_left[s];
  int32_t& goal = c.goal[s];
  int32_t& path_length = c.path_length[s];
  int32_t& target = c.target[s];
  int32_t& target_kind = c.target_kind[s];
  int32_t& target_peak = c.target_peak[s];
  const std::span<int32_t> path = c.path.subspan(s * kFbePathCapacity, kFbePathCapacity);
  auto act = [&](Action a) { c.action[s] = static_cast<int32_t>(a); };
  auto count = [&](PolicyFallback fallback) {
    if (!c.fallbacks.empty())
      ++c.fallbacks[s * kPolicyFallbackCount + static_cast<size_t>(fallback)];
  };
  auto forgetTarget = [&] {
    target = -1;
    target_kind = static_cast<int32_t>(FbeTarget::kNone);
    target_peak = -1;
  };
  // Nothing reachable: have mapping forget the map before the next frame, and spin again.
  auto resetMapAndSpin = [&] {
    c.reset_requests[s] = 1;
    count(PolicyFallback::kMapReset);
    c.bump_count[s] = 0;
    c.visited_count[s] = 0;
    forgetTarget();
    spin_left = std::max(config.spin_turns, 1) - 1;
    mode = static_cast<int32_t>(FbeMode::kSpin);
    act(Action::kTurnLeft);
  };

  // Last tick's explore goal: reached and still a frontier, it is remembered as visited below.
  const int32_t previous_goal = mode == static_cast<int32_t>(FbeMode::kExplore) ? goal : -1;
  path_length = 0;
  goal = -1;
  if (spin_left > 0) {
    --spin_left;
    mode = static_cast<int32_t>(FbeMode::kSpin);
    act(Action::kTurnLeft);
    return;
  }

  const Pose pose = c.pose[s];
  const Vec2f origin = c.origin[s];
  const Vec2f position{pose.position.x, pose.position.z};
  const PlanGrid grid{layout, c.occupancy.data() + map_offset,
                      c.blocked.data() + static_cast<size_t>(s) * blockedWords(layout)};
  const int32_t start = worldToCell(layout, origin, position.x, position.y);
  if (start < 0) {
    act(Action::kStop);
    return;
  }

  // A forward step that did not take: remember the cells just ahead as obstacles.
  bool bumped = false;
  if (c.prev_action[s] == static_cast<int32_t>(Action::kMoveForward)) {
    const Vec2f before{c.prev_pose[s].position.x, c.prev_pose[s].position.z};
    const bool failed = !c.failed.empty() && c.failed[s] != 0;
    if (failed || length(position - before) < 0.5f * config.forward_m) {
      bumped = true;
      const Vec3f ahead = forwardOf(pose.yaw);
      for (const float d : {layout.cell_m, 2.0f * layout.cell_m}) {
        const int32_t cell =
            worldToCell(layout, origin, position.x + ahead.x * d, position.y + ahead.z * d);
        if (cell < 0 || cell == start) continue;
        c.bumps[s * kFbeBumpCapacity + static_cast<size_t>(c.bump_count[s] % kFbeBumpCapacity)] =
            cell;
        ++c.bump_count[s];
      }
    }
  }
  const std::span<const int32_t> avoid = c.bumps.subspan(
      s * kFbeBumpCapacity, static_cast<size_t>(std::min(c.bump_count[s], kFbeBumpCapacity)));
  // A frontier goal reached that stayed a frontier: nothing seen from there uncovers it (an
  // unknown pocket behind furniture), so it is remembered and no goal any more.
  const std::span<int32_t> visited =
      c.visited.subspan(s * kFbeVisitedCapacity, kFbeVisitedCapacity);
  auto visitIfReached = [&](int32_t cell) {
    if (cell < 0 || !isFrontierCell(grid, cell) ||
        length(cellCentre(layout, origin, cell) - position) > config.min_frontier_distance_m)
      return false;
    visited[static_cast<size_t>(c.visited_count[s] % kFbeVisitedCapacity)] = cell;
    ++c.visited_count[s];
    return true;
  };
  visitIfReached(previous_goal);
  auto excluded = [&] {
    return FrontierExclusions{
        avoid,
        visited.first(static_cast<size_t>(std::min(c.visited_count[s], kFbeVisitedCapacity)))};
  };
  auto follow = [&](const PathResult& result, Vec2f fallback) {
    act(followPath(config, result, path, path_length, pose, origin, fallback, bumped));
  };
  // Near enough that the next step would overshoot it.
  auto reached = [&](int32_t cell) {
    return length(cellCentre(layout, origin, cell) - position) <= config.lookahead_m;
  };
  auto planTo = [&](int32_t cell) {
    return planPath(grid, start, std::span<const int32_t>(&cell, 1), ws.search, path, avoid);
  };

  // The saliency peak: the first cell of the largest value, in index order.
  const float* saliency = c.saliency.data() + map_offset;
  const int32_t peak = saliencyPeak(saliency, layout.cells());
  const float peak_value = saliency[peak];
  const bool fired = !c.fired.empty() && c.fired[s] != 0;
  const bool was_exploiting = mode == static_cast<int32_t>(FbeMode::kExploit);
  const bool exploit =
      peak_value > config.saliency_threshold || (peak_value > 0.0f && (fired || was_exploiting));

  if (exploit) {
    mode = static_cast<int32_t>(FbeMode::kExploit);
    goal = peak;
    // Within reach of the goal region: face it, then STOP. Reach is measured to the nearest
    // region cell's centre, less half a cell diagonal, so that the object itself is in reach.
    const int32_t near = nearestRegionCell(config, saliency, peak, origin, position);
    const Vec2f near_xz = cellCentre(layout, origin, near);
    const float reach =
        config.stop_distance_m - 0.5f * std::numbers::sqrt2_v<float> * layout.cell_m;
    if (length(near_xz - position) <= reach) {
      const Action a = steerToward(pose, near_xz, degToRad(config.turn_threshold_deg));
      act(a == Action::kMoveForward ? Action::kStop : a);
      return;
    }
    // A frontier target is kept until reached, or until it is no frontier any more.
    if (target_kind == static_cast<int32_t>(FbeTarget::kFrontier)) {
      if (target_peak == peak && !visitIfReached(target) && isFrontierCell(grid, target) &&
          frontierCandidate(config, grid, origin, position, excluded(), target)) {
        const PathResult result = planTo(target);
        if (result.found()) return follow(result, cellCentre(layout, origin, target));
      }
      forgetTarget();
    }
    if (target_kind == static_cast<int32_t>(FbeTarget::kLine)) {
      if (target_peak != peak || reached(target)) {  // a new peak, or reached out of reach
        forgetTarget();
      } else if (!grid.passable(target) || contains(avoid, target)) {
        count(PolicyFallback::kRetarget);
        forgetTarget();
      }
    }
    if (target_kind == static_cast<int32_t>(FbeTarget::kNone)) {
      target = lineTarget(grid, origin, near_xz, position, avoid);
      if (target >= 0) {
        target_kind = static_cast<int32_t>(FbeTarget::kLine);
        target_peak = peak;
      }
    }
    if (target_kind == static_cast<int32_t>(FbeTarget::kLine) && !reached(target)) {
      const PathResult result = planTo(target);
      if (result.found()) return follow(result, near_xz);
    }
    // No path to the line target, or standing on it still out of reach: explore on toward
    // the goal through the frontier nearest it.
    const int32_t frontier =
        frontierNearest(config, grid, start, origin, position, near_xz, excluded(), ws);
    if (frontier >= 0) {
      count(PolicyFallback::kGoalFrontier);
      target = frontier;
      target_kind = static_cast<int32_t>(FbeTarget::kFrontier);
      target_peak = peak;
      return follow(settledPath(ws.search, frontier, path), cellCentre(layout, origin, frontier));
    }
    return resetMapAndSpin();
  }

  forgetTarget();
  mode = static_cast<int32_t>(FbeMode::kExplore);
  if (explore == FbeExplore::kLeave) return;  // the caller explores
  const int32_t clusters = findFrontiers(grid, config.min_frontier_cells, ws.frontiers);
  const FrontierExclusions exclusions = excluded();
  int32_t goal_count = 0;
  for (int32_t k = 0; k < clusters; ++k) {
    const FrontierCluster& cluster = ws.frontiers.clusters[static_cast<size_t>(k)];
    for (int32_t i = cluster.first; i < cluster.first + cluster.count; ++i) {
      const int32_t cell = ws.frontiers.cells[static_cast<size_t>(i)];
      if (frontierCandidate(config, grid, origin, position, exclusions, cell))
        ws.goals[static_cast<size_t>(goal_count++)] = cell;
    }
  }
  const PathResult result = planPath(
      grid, start, std::span<const int32_t>(ws.goals.data(), goal_count), ws.search, path, avoid);
  if (!result.found()) return resetMapAndSpin();
  goal = result.goal;
  follow(result, cellCentre(layout, origin, goal));
}

}  // namespace

FbePolicy::FbePolicy(const FbeConfig& config, int32_t capacity)
    : config_(config), scratch_(capacity) {}

void FbePolicy::addColumns(Table& table) { addFbeColumns(table); }

void FbePolicy::reset(Table& table, int32_t slot) { resetFbe(table, slot, config_); }

int64_t FbePolicy::act(Table& table) { return fbePolicySystem(config_, scratch_, table); }

int64_t FbePolicy::exploit(Table& table, std::vector<int32_t>& exploring) {
  const int64_t processed = fbePolicySystem(config_, scratch_, table, FbeExplore::kLeave);
  const std::span<const int32_t> mode = table.get(kFbeMode);
  const bool all_active = !table.has(kActive.name);
  const std::span<const int32_t> active = all_active ? mode : table.get(kActive);
  exploring.clear();
  for (size_t s = 0; s < mode.size(); ++s)
    if ((all_active || active[s] != 0) && mode[s] != static_cast<int32_t>(FbeMode::kExploit))
      exploring.push_back(static_cast<int32_t>(s));
  return processed;
}

RandomExplorer::RandomExplorer(const FbeConfig& config, int32_t capacity) : fbe_(config, capacity) {
  slots_.reserve(static_cast<size_t>(capacity));
}

ForwardFailures::ForwardFailures(const Table& table) {
  if (!table.has(kActionFailed.name) || !table.has(kExecutedAction.name)) return;
  failed_ = table.get(kActionFailed);
  executed_ = table.get(kExecutedAction);
}

int64_t RandomExplorer::act(Table& table) {
  const int64_t processed = fbe_.exploit(table, slots_);
  const ForwardFailures forward_failed(table);
  const std::span<int32_t> action = table.get(kAction);
  const std::span<Rng> rng = table.get(kPolicyRng);
  for (const int32_t slot : slots_) {
    const auto s = static_cast<size_t>(slot);
    // MOVE_FORWARD, TURN_LEFT, TURN_RIGHT are consecutive: masking forward starts at TURN_LEFT.
    const Action first = forward_failed(s) ? Action::kTurnLeft : Action::kMoveForward;
    action[s] = static_cast<int32_t>(
        rng[s].uniformInt(static_cast<int32_t>(first), static_cast<int32_t>(Action::kTurnRight)));
  }
  return processed;
}

int64_t fbePolicySystem(const FbeConfig& config, FbeScratch& scratch, Table& table,
                        FbeExplore explore) {
  FbeScratch::Impl& impl = scratch.impl();
  COW_ASSERT(static_cast<int32_t>(impl.active.size()) >= table.capacity());
  int32_t count = table.capacity();
  if (table.has(kActive.name)) {
    count = activeSlots(table.get(kActive), impl.active);
  } else {
    for (int32_t s = 0; s < count; ++s) impl.active[static_cast<size_t>(s)] = s;
  }

  const Table& read = table;
  Columns c;
  c.pose = read.get(kEstimatedPose);
  c.origin = read.get(kMapOrigin);
  c.occupancy = read.get(kMapOccupancy);
  c.blocked = read.get(kMapBlocked);
  c.saliency = read.get(kMapSaliency);
  if (table.has(kLocalizerFired.name)) c.fired = read.get(kLocalizerFired);
  c.action = table.get(kAction);
  c.mode = table.get(kFbeMode);
  c.spin_left = table.get(kFbeSpinLeft);
  c.goal = table.get(kFbeGoal);
  c.path = table.get(kFbePath);
  c.path_length = table.get(kFbePathLength);
  c.target = table.get(kFbeTarget);
  c.target_kind = table.get(kFbeTargetKind);
  c.target_peak = table.get(kFbeTargetPeak);
  if (table.has(kMetricFallbacks.name)) c.fallbacks = table.get(kMetricFallbacks);
  c.reset_requests = table.get(kMapResetRequest);
  c.bumps = table.get(kFbeBumps);
  c.bump_count = table.get(kFbeBumpCount);
  c.visited = table.get(kFbeVisited);
  c.visited_count = table.get(kFbeVisitedCount);
  c.prev_action = table.get(kFbePrevAction);
  c.prev_pose = table.get(kFbePrevPose);
  if (table.has(kActionFailed.name)) c.failed = read.get(kActionFailed);
  const auto cells = static_cast<size_t>(config.grid.cells());
  COW_ASSERT(c.occupancy.size() == static_cast<size_t>(table.capacity()) * cells);

  tbb::parallel_for(
      tbb::blocked_range<int32_t>(0, count, 1),
      traced([&](const tbb::blocked_range<int32_t>& range) {
        const int thread = tbb::this_task_arena::current_thread_index();
        COW_ASSERT(thread >= 0 && static_cast<size_t>(thread) < impl.workspaces.size());
        Workspace& ws = *impl.workspaces[static_cast<size_t>(thread)];
        if (ws.goals.size() != cells) ws.goals.resize(cells);
        for (int32_t i = range.begin(); i != range.end(); ++i) {
          const size_t slot = static_cast<size_t>(impl.active[static_cast<size_t>(i)]);
          policySlot(config, explore, ws, c, static_cast<int32_t>(slot));
          c.prev_pose[slot] = c.pose[slot];
          // A slot left to the caller walks as the caller chooses: no step of FBE's to judge on
          // the next tick, and no plan that failed, so no map to forget.
          const bool left = explore == FbeExplore::kLeave &&
                            c.mode[slot] != static_cast<int32_t>(FbeMode::kExploit);
          c.prev_action[slot] = left ? kNoAction : c.action[slot];
          if (left) c.reset_requests[slot] = 0;
        }
      }));
  return count;
}

}  // namespace cow
