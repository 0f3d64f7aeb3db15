// The frontier-based exploration policy's per-slot state: what it is doing (spin, explore,
// exploit), where it is going and the A* path it follows, kept for re-planning, videos and tests.
#pragma once

#include <cstdint>

#include "components/pose.hpp"
#include "engine/table.hpp"

namespace cow {

enum class FbeMode : int32_t {
  kSpin = 0,     // turning in place to look around (episode start, after a map reset)
  kExplore = 1,  // heading for the nearest reachable frontier
  kExploit = 2,  // heading for the highest-saliency region of the map, STOP when close
};

// What the exploit target (kFbeTarget) is.
enum class FbeTarget : int32_t {
  kNone = 0,
  kLine = 1,      // the first passable cell on the line from the goal region toward the agent
  kFrontier = 2,  // the reachable frontier cell nearest the goal region (no path to a kLine)
};

// Cells of the stored path; a longer path keeps its first kFbePathCapacity cells (the planner
// only looks a few cells ahead).
inline constexpr int32_t kFbePathCapacity = 1024;

// Cells remembered as obstacles after failed forward steps (a ring: the oldest is forgotten).
inline constexpr int32_t kFbeBumpCapacity = 32;
// Frontier cells remembered as visited (a ring, like the bumps).
inline constexpr int32_t kFbeVisitedCapacity = 64;

// FbeMode of the action chosen this tick.
inline constexpr ColumnKey<int32_t> kFbeMode{"fbe_mode"};
// TURN_LEFTs still to come in the current spin; 0 when not spinning.
inline constexpr ColumnKey<int32_t> kFbeSpinLeft{"fbe_spin_left"};
// Map cell index (MapGrid::index) the slot is heading for: the frontier target in
// explore, the saliency peak in exploit; -1 when none.
inline constexpr ColumnKey<int32_t> kFbeGoal{"fbe_goal"};
// [kFbePathCapacity] int32: the current A* path as map cell indices, the agent's cell first.
inline constexpr ColumnKey<int32_t> kFbePath{"fbe_path"};
// Cells of kFbePath in use (0 when there is no path).
inline constexpr ColumnKey<int32_t> kFbePathLength{"fbe_path_length"};
// [kFbeBumpCapacity] int32: map cells a MOVE_FORWARD ran into, which A* then avoids, so that
// a step the map allows but the world refuses is not repeated forever.
inline constexpr ColumnKey<int32_t> kFbeBumps{"fbe_bumps"};
// Bumps recorded since the episode start or the last map reset; kFbeBumps holds the last
// kFbeBumpCapacity of them, the next one going to index count % kFbeBumpCapacity.
inline constexpr ColumnKey<int32_t> kFbeBumpCount{"fbe_bump_count"};
// [kFbeVisitedCapacity] int32: frontier cells the agent reached and that stayed frontiers (an
// unknown pocket behind furniture no view can reach), as CoW's visited frontiers: cells within
// 2 cells of one are no goal any more, so the agent does not swing between two of them.
inline constexpr ColumnKey<int32_t> kFbeVisited{"fbe_visited"};
// Visited frontiers recorded since the episode start or the last map reset; the next one goes
// to index count % kFbeVisitedCapacity.
inline constexpr ColumnKey<int32_t> kFbeVisitedCount{"fbe_visited_count"};
// The estimated pose and the action of the previous tick, to notice a forward step that did
// not move the agent.
inline constexpr ColumnKey<Pose> kFbePrevPose{"fbe_prev_pose"};
inline constexpr ColumnKey<int32_t> kFbePrevAction{"fbe_prev_action"};
// The exploit target: a map cell (-1: none), its FbeTarget kind, and the saliency peak it was
// derived for. Kept across ticks like CoW's region-of-interest targets; derived again when it
// turns impassable (a retarget), when the peak moves, or once a frontier target is reached.
inline constexpr ColumnKey<int32_t> kFbeTarget{"fbe_target"};
inline constexpr ColumnKey<int32_t> kFbeTargetKind{"fbe_target_kind"};
inline constexpr ColumnKey<int32_t> kFbeTargetPeak{"fbe_target_peak"};

}  // namespace cow
