#include "systems/policy/fbe.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>

#include "components/episode.hpp"
#include "components/map.hpp"
#include "components/odometry.hpp"
#include "components/saliency.hpp"
#include "engine/error.hpp"

namespace cow {

int32_t findFrontiers(const PlanGrid& grid, int32_t min_cells, FrontierWorkspace& frontiers) {
  constexpr uint8_t kUnknown = static_cast<uint8_t>(MapCell::kUnknown);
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
    for (int32_t col = 0; col < size; ++col) {
      if (occ[col] != kFree) continue;
      m[col] = (col > 0 && occ[col - 1] == kUnknown) ||
               (col + 1 < size && occ[col + 1] == kUnknown) ||
               (row > 0 && occ[col - size] == kUnknown) ||
               (row + 1 < size && occ[col + size] == kUnknown);
    }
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
  std::span<const uint8_t> occupancy, blocked;
  std::span<const float> saliency;
  std::span<const int32_t> fired;   // empty: the localizer never fires
  std::span<const int32_t> failed;  // empty: no failure check runs
  std::span<int32_t> action, mode, spin_left, goal, path, path_length, resets, reset_requests;
  std::span<int32_t> bumps, bump_count, prev_action;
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
  table.add(kFbeMapResets);
  table.add(kFbeBumps, {kFbeBumpCapacity});
  table.add(kFbeBumpCount);
  table.add(kFbePrevPose);
  table.add(kFbePrevAction);
}

void resetFbe(Table& table, int32_t slot, const FbeConfig& config) {
  table.slot(kFbeMode, slot)[0] = static_cast<int32_t>(FbeMode::kSpin);
  table.slot(kFbeSpinLeft, slot)[0] = std::max(config.spin_turns, 0);
  table.slot(kFbeGoal, slot)[0] = -1;
  table.slot(kFbePathLength, slot)[0] = 0;
  table.slot(kFbeMapResets, slot)[0] = 0;
  table.slot(kFbeBumpCount, slot)[0] = 0;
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

void policySlot(const FbeConfig& config, Workspace& ws, const Columns& c, int32_t slot) {
  const MapGrid& layout = config.grid;
  const size_t s = static_cast<size_t>(slot);
  const size_t map_offset = s * static_cast<size_t>(layout.cells());
  int32_t& mode = c.mode[s];
  int32_t& spin_left = c.spin_left[s];
  int32_t& goal = c.goal[s];
  int32_t& path_length = c.path_length[s];
  const std::span<int32_t> path = c.path.subspan(s * kFbePathCapacity, kFbePathCapacity);
  auto act = [&](Action a) { c.action[s] = static_cast<int32_t>(a); };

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
  const PlanGrid grid{layout, c.occupancy.data() + map_offset, c.blocked.data() + map_offset};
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
    const Vec2f peak_xz = cellCentre(layout, origin, peak);
    if (length(peak_xz - position) <= config.stop_distance_m) {
      const Action a = steerToward(pose, peak_xz, degToRad(config.turn_threshold_deg));
      act(a == Action::kMoveForward ? Action::kStop : a);
      return;
    }
    // Goal cells: passable and near enough that standing in one (anywhere in the cell) is
    // within stop_distance_m of the peak's centre.
    const float radius = config.stop_distance_m - layout.cell_m;
    const int32_t reach = static_cast<int32_t>(std::ceil(radius / layout.cell_m));
    const int32_t pc = layout.col(peak), pr = layout.row(peak);
    const int32_t last = layout.size - 1;
    int32_t goal_count = 0;
    for (int32_t row = std::max(0, pr - reach); row <= std::min(last, pr + reach); ++row) {
      for (int32_t col = std::max(0, pc - reach); col <= std::min(last, pc + reach); ++col) {
        const int32_t cell = layout.index(col, row);
        if (grid.passable(cell) && length(cellCentre(layout, origin, cell) - peak_xz) <= radius)
          ws.goals[static_cast<size_t>(goal_count++)] = cell;
      }
    }
    const PathResult result = planPath(
        grid, start, std::span<const int32_t>(ws.goals.data(), goal_count), ws.search, path, avoid);
    if (!result.found()) {
      act(Action::kStop);
      return;
    }
    act(followPath(config, result, path, path_length, pose, origin, peak_xz, bumped));
    return;
  }

  const int32_t clusters = findFrontiers(grid, config.min_frontier_cells, ws.frontiers);
  int32_t goal_count = 0;
  for (int32_t k = 0; k < clusters; ++k) {
    const FrontierCluster& cluster = ws.frontiers.clusters[static_cast<size_t>(k)];
    for (int32_t i = cluster.first; i < cluster.first + cluster.count; ++i) {
      const int32_t cell = ws.frontiers.cells[static_cast<size_t>(i)];
      if (grid.passable(cell) &&
          length(cellCentre(layout, origin, cell) - position) > config.min_frontier_distance_m)
        ws.goals[static_cast<size_t>(goal_count++)] = cell;
    }
  }
  const PathResult result = planPath(
      grid, start, std::span<const int32_t>(ws.goals.data(), goal_count), ws.search, path, avoid);
  if (!result.found()) {
    c.reset_requests[s] = 1;  // mapping clears the map before the next frame
    ++c.resets[s];
    c.bump_count[s] = 0;
    spin_left = std::max(config.spin_turns, 1) - 1;
    mode = static_cast<int32_t>(FbeMode::kSpin);
    act(Action::kTurnLeft);
    return;
  }
  mode = static_cast<int32_t>(FbeMode::kExplore);
  goal = result.goal;
  act(followPath(config, result, path, path_length, pose, origin, cellCentre(layout, origin, goal),
                 bumped));
}

}  // namespace

FbePolicy::FbePolicy(const FbeConfig& config, int32_t capacity)
    : config_(config), scratch_(capacity) {}

void FbePolicy::addColumns(Table& table) { addFbeColumns(table); }

void FbePolicy::reset(Table& table, int32_t slot) { resetFbe(table, slot, config_); }

int64_t FbePolicy::act(Table& table) { return fbePolicySystem(config_, scratch_, table); }

int64_t fbePolicySystem(const FbeConfig& config, FbeScratch& scratch, Table& table) {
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
  c.resets = table.get(kFbeMapResets);
  c.reset_requests = table.get(kMapResetRequest);
  c.bumps = table.get(kFbeBumps);
  c.bump_count = table.get(kFbeBumpCount);
  c.prev_action = table.get(kFbePrevAction);
  c.prev_pose = table.get(kFbePrevPose);
  if (table.has(kActionFailed.name)) c.failed = read.get(kActionFailed);
  const auto cells = static_cast<size_t>(config.grid.cells());
  COW_ASSERT(c.occupancy.size() == static_cast<size_t>(table.capacity()) * cells);

  tbb::parallel_for(
      tbb::blocked_range<int32_t>(0, count, 1), [&](const tbb::blocked_range<int32_t>& range) {
        const int thread = tbb::this_task_arena::current_thread_index();
        COW_ASSERT(thread >= 0 && static_cast<size_t>(thread) < impl.workspaces.size());
        Workspace& ws = *impl.workspaces[static_cast<size_t>(thread)];
        if (ws.goals.size() != cells) ws.goals.resize(cells);
        for (int32_t i = range.begin(); i != range.end(); ++i) {
          const size_t slot = static_cast<size_t>(impl.active[static_cast<size_t>(i)]);
          policySlot(config, ws, c, static_cast<int32_t>(slot));
          c.prev_pose[slot] = c.pose[slot];
          c.prev_action[slot] = c.action[slot];
        }
      });
  return count;
}

}  // namespace cow
