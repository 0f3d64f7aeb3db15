// The act system: integrates each active slot's chosen action on its true pose against the
// scene's navmesh (slide or fail on collision, optional actuation noise) and records the outcome.
#pragma once

#include <cstdint>
#include <memory>
#include <span>

#include "engine/config.hpp"
#include "engine/table.hpp"
#include "scenes/navmesh.hpp"

namespace cow {

// Yaw brought into (-pi, pi], radians.
float wrapYaw(float yaw);

// Navmesh queries for the act and reward systems: one NavQuery per (worker thread, navmesh), each
// made the first time that thread queries that scene and kept for the scratch's lifetime
// (NavQuery is not thread-safe and its construction allocates). Built for a list of navmeshes; the
// navmeshes must outlive it and actSystem must be given the same list.
class ActScratch {
 public:
  explicit ActScratch(std::span<const NavMesh* const> navmeshes = {});
  ~ActScratch();
  // Forgets every query and takes a new list (a house was loaded or replaced).
  void reset(std::span<const NavMesh* const> navmeshes);
  ActScratch(const ActScratch&) = delete;
  ActScratch& operator=(const ActScratch&) = delete;

  // The calling thread's query on navmeshes[scene].
  NavQuery& query(size_t scene);

  struct Impl;  // defined in act.cpp
  Impl& impl() { return *impl_; }

 private:
  std::unique_ptr<Impl> impl_;
};

// Adds kExecutedAction (every slot kNoAction) unless the table has it; act, failure_check and
// odometry all read it, whichever adds its columns first.
void addExecutedActionColumn(Table& table);

// Adds the columns the act system reads and writes that the table does not have yet: kTruePose,
// kAction, kActionSuccess, kCollided, kExecutedAction and kActuationRng.
void addActColumns(Table& table);

// Starts a slot's episode for the act system: seeds its actuation stream from
// (run_seed, episode_id, rng_streams::kActuation) and clears kExecutedAction (kNoAction),
// kActionSuccess and kCollided.
void resetActuationStream(Table& table, int32_t slot, uint64_t run_seed, int64_t episode_id);

// For every active slot (kActive; absent: all) whose kAction is not kNoAction (a new episode,
// nothing chosen yet: the slot is left as it is), executes kAction on kTruePose in the navmesh
// navmeshes[kSceneIndex] (absent: 0):
// - MOVE_FORWARD: config.actions.forward_m along forwardOf(yaw) through moveAlongSurface; on a
//   collision, kSlide keeps the slid position, kFail leaves the pose as it was.
// - TURN_LEFT / TURN_RIGHT: yaw +/- config.actions.turn_deg (left increases yaw).
// - STOP: nothing.
// Actuation noise kRobothor draws from the slot's kActuationRng (reset it at episode start):
// MOVE_FORWARD travels forward_m + N(0.001, 0.005) m and then the body's yaw drifts by
// N(0, 0.25 deg) (unless a kFail collision kept it still); a turn adds N(0, 0.5 deg). Each
// action draws the same number of values whatever its outcome. Yaw is kept in (-pi, pi].
// Writes kTruePose, kExecutedAction, kCollided (1 when a MOVE_FORWARD missed its target by more
// than 1 mm) and kActionSuccess (1 when the position moved by more than 1 mm or the yaw by more
// than 1e-4 rad). Each slot depends only on its own columns, so the result does not change with
// the thread count, the batch size or the slot. Allocation-free once every worker thread has
// made its queries.
void actSystem(const Config& config, std::span<const NavMesh* const> navmeshes, ActScratch& scratch,
               Table& table);

}  // namespace cow
