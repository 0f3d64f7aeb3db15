// Frontier-based exploration with an exploit planner, CLIP on Wheels' policy: spin 360 degrees,
// walk to the nearest reachable frontier (A* on the slot's map, re-planned every step), reset
// the map when no frontier is reachable, and once the map holds a salient region go to it as
// CoW's agent does (a target on the line from the region toward the agent, else the frontier
// nearest the region, else a map reset), face it and STOP within reach, never before.
#pragma once

#include <cstdint>
#include <memory>
#include <span>
#include <vector>

#include "components/action.hpp"
#include "components/explore.hpp"
#include "components/pose.hpp"
#include "engine/table.hpp"
#include "systems/policy/astar.hpp"
#include "systems/policy/policy.hpp"

namespace cow {

struct FbeConfig {
  int32_t spin_turns = 12;           // TURN_LEFTs of a spin: 360 degrees at 30 per turn
  float turn_threshold_deg = 15.0f;  // turn while the waypoint is further off the heading
  float lookahead_m = 0.25f;       // the waypoint: first path cell farther than this from the agent
  int32_t min_frontier_cells = 3;  // smaller frontier clusters are ignored
  float min_frontier_distance_m = 0.5f;  // frontier cells this close to the agent are ignored
  // Exploit once a map cell's saliency exceeds this, or the localizer fired on this frame and
  // the map holds any saliency at all.
  float saliency_threshold = 0.5f;
  float stop_distance_m = 1.0f;  // STOP within this distance of the goal region, facing it
  // The goal region: cells within region_radius_m of the saliency peak whose saliency is at
  // least region_fraction of the peak's (a large object is reached at its near side).
  float region_radius_m = 2.0f;
  float region_fraction = 0.5f;
  float forward_m = 0.25f;  // MOVE_FORWARD's step; moving under half of it is a bump
  MapGrid grid;             // the map's cell size and side (the mapping system's)
};

// A frontier cluster: an 8-connected set of frontier cells (free cells with an unknown
// 4-neighbour; the grid's border is not unknown). Its target is its cell nearest the agent by
// path length, so a cluster is as far away as its nearest reachable cell.
struct FrontierCluster {
  int32_t first = 0;  // its cells are FrontierWorkspace::cells[first, first + count), ascending
  int32_t count = 0;
  Vec2f centroid;       // mean (column, row) of its cells
  int32_t target = -1;  // after rankFrontiers: the reachable cell nearest the agent, -1: none
  int32_t cost = -1;    // path cost to target in kStraightCost units, -1 when unreachable
};

// Frontier buffers for one thread, a cell each, sized by the first search (and again for a grid
// of another size).
struct FrontierWorkspace {
  std::vector<int32_t> cells;             // frontier cells grouped by cluster
  std::vector<FrontierCluster> clusters;  // clusters[0, cluster_count)
  std::vector<uint8_t> mark;              // per cell: frontier flags (work array)
  std::vector<int32_t> queue;             // flood-fill queue
  int32_t cluster_count = 0;
};

// A free cell with an unknown 4-neighbour (the grid's border is not unknown).
bool isFrontierCell(const PlanGrid& grid, int32_t cell);

// Finds the frontier clusters with at least min_cells cells, in the order of their lowest cell
// index; returns how many. Allocation-free.
int32_t findFrontiers(const PlanGrid& grid, int32_t min_cells, FrontierWorkspace& frontiers);

// Sets each cluster's target and cost from the agent's cell `start` (one Dijkstra over the
// grid) and sorts the clusters by cost, the unreachable last, ties by lowest cell index.
void rankFrontiers(const PlanGrid& grid, int32_t start, FrontierWorkspace& frontiers,
                   AStarWorkspace& search);

// The heading error to turn through to face world point (x, z) = target from `pose`, in
// (-pi, pi]; positive means the target is to the left.
float headingError(const Pose& pose, Vec2f target);
// TURN_LEFT / TURN_RIGHT (the shorter way) while |heading error| > threshold, else
// MOVE_FORWARD.
Action steerToward(const Pose& pose, Vec2f target, float turn_threshold_rad);
// The index in `path` of the waypoint: its first cell whose centre is farther than lookahead_m
// from `position` (world x, z); the last cell when none is. `path` must not be empty.
int32_t waypointIndex(const MapGrid& grid, Vec2f origin, std::span<const int32_t> path,
                      Vec2f position, float lookahead_m);

// Per-thread workspaces for the policy (one per TBB worker of the current arena) and the
// active-slot list: allocated once, reused every tick.
class FbeScratch {
 public:
  explicit FbeScratch(int32_t capacity);
  ~FbeScratch();
  FbeScratch(const FbeScratch&) = delete;
  FbeScratch& operator=(const FbeScratch&) = delete;

  struct Impl;  // defined in fbe.cpp
  Impl& impl() { return *impl_; }

 private:
  std::unique_ptr<Impl> impl_;
};

// Adds the components/explore.hpp columns (mode, spin, goal, path, bumps, target) to the table.
void addFbeColumns(Table& table);

// Episode start: a full spin (config.spin_turns) comes first; no path, bumps or target.
void resetFbe(Table& table, int32_t slot, const FbeConfig& config = {});

// Per active slot (kActive; absent: every slot), writes kAction, kMapResetRequest and the explore
// columns from kEstimatedPose, the slot's map (kMapOccupancy, kMapBlocked, kMapSaliency,
// kMapOrigin) and kLocalizerFired (absent: 0), and counts its fallbacks in kMetricFallbacks
// (absent: not counted):
// - spin: TURN_LEFT while kFbeSpinLeft > 0, before anything else;
// - exploit when the map's saliency peak qualifies (FbeConfig::saliency_threshold; once in
//   exploit, any saliency keeps it there), heading for the goal region (FbeConfig): within
//   stop_distance_m of its nearest cell (less half a cell diagonal), turn to face that cell,
//   then STOP. Else, as CoW: a target (kFbeTarget) kept across ticks, the first passable cell
//   on the line from the region's nearest cell toward the agent, derived again when it turns
//   impassable (PolicyFallback::kRetarget) or the peak moves; A* to it and follow. No path, or
//   standing on it out of reach: the reachable frontier cell nearest the region, kept until
//   reached (kGoalFrontier). Neither: a map reset and a spin, as below (kMapReset). Never STOP
//   out of reach: an unreachable goal ends at the step limit;
// - explore: A* to the nearest frontier cell of the clusters of at least min_frontier_cells,
//   farther than min_frontier_distance_m, and follow the path; none reachable: request a map
//   reset (kMapResetRequest, which mapping performs) and spin again (kMapReset). A frontier goal
//   reached (within min_frontier_distance_m) that stayed a frontier is remembered as visited
//   (kFbeVisited, as CoW's visited frontiers): no cell within 2 cells of one is a goal again
//   until a map reset;
// - the pose off the map: STOP (nothing can be planned).
// Following a path: steer toward its waypoint (waypointIndex); right after a bump (a
// MOVE_FORWARD that moved under forward_m / 2, or kActionFailed) toward the next path cell,
// with the cells 1 and 2 cells ahead of the bumped pose added to the cells A* avoids.
// Reads kActionFailed when present. Re-plans every tick; the result depends only on the slot's
// own columns, whatever the thread count or the batch. Returns the number of slots processed.
//
// With FbeExplore::kLeave, for an explorer that wraps FBE and drives the slots FBE does not
// exploit: the spin countdown, the off-map check and the exploit decision run as above, and
// exploit in full; every other slot is left to the caller, whose kAction it is to write. Such a
// slot costs no frontier search or A* (mode kExplore, or kSpin while a spin holds off exploit; no
// goal, path or target), requests no map reset (the caller has no plan to fail; exploit's own
// map-reset fallback leaves the slot to the caller, its request dropped), and has no bump judged
// on its next tick (kFbePrevAction = kNoAction: FBE did not choose its action).
enum class FbeExplore : int32_t { kPlan, kLeave };
int64_t fbePolicySystem(const FbeConfig& config, FbeScratch& scratch, Table& table,
                        FbeExplore explore = FbeExplore::kPlan);

// FBE behind the Policy interface, for `capacity` slots.
class FbePolicy final : public Policy {
 public:
  FbePolicy(const FbeConfig& config, int32_t capacity);
  const char* name() const override { return "fbe"; }
  void addColumns(Table& table) override;
  void reset(Table& table, int32_t slot) override;
  int64_t act(Table& table) override;
  // The mode decision and exploit only (FbeExplore::kLeave), for an explorer that drives the
  // other slots: `exploring` gets the active slots that do not exploit, ascending. Returns the
  // number of slots processed.
  int64_t exploit(Table& table, std::vector<int32_t>& exploring);

 private:
  FbeConfig config_;
  FbeScratch scratch_;
};

// The failure check rule of the explorers that wrap FBE (RandomExplorer, LearnedExplorer): where
// the failure check runs (kActionFailed and kExecutedAction present, as failure_check adds them)
// and flagged the slot's last action, a MOVE_FORWARD, as failed, the explorer does not walk into
// the obstacle again on this tick: MOVE_FORWARD is masked out of its choice, which falls on
// TURN_LEFT or TURN_RIGHT. Without the check nothing is masked.
class ForwardFailures {
 public:
  explicit ForwardFailures(const Table& table);
  bool operator()(size_t slot) const {
    return !failed_.empty() && failed_[slot] != 0 &&
           executed_[slot] == static_cast<int32_t>(Action::kMoveForward);
  }

 private:
  std::span<const int32_t> failed_, executed_;  // empty: no failure check runs
};

// The random baseline explorer: uniformly random MOVE_FORWARD, TURN_LEFT and TURN_RIGHT (one
// kPolicyRng draw a tick; after a forward step ForwardFailures flags, uniformly TURN_LEFT or
// TURN_RIGHT) until the localizer fires, then CoW's exploit exactly as FBE runs it
// (FbePolicy::exploit: FBE decides every slot's mode and exploits; the rest are this walk's, with
// no map resets: a random walk has no plan to fail).
class RandomExplorer final : public Policy {
 public:
  RandomExplorer(const FbeConfig& config, int32_t capacity);
  const char* name() const override { return "random"; }
  void addColumns(Table& table) override { fbe_.addColumns(table); }
  void reset(Table& table, int32_t slot) override { fbe_.reset(table, slot); }
  int64_t act(Table& table) override;

 private:
  FbePolicy fbe_;
  std::vector<int32_t> slots_;  // this tick's exploring slots
};

}  // namespace cow
