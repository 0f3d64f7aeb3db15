// The policy interface: from each active slot's map, estimated pose and localizer output, the
// action to take (kAction). One virtual call per batch, never per slot; an implementation
// handles every active slot in that call. FBE (systems/policy/fbe.hpp) is one; learned
// explorers plug in the same way. A policy writes kAction and its own columns only: to have a
// slot's map cleared it sets kMapResetRequest, and mapping clears the map before it folds in
// the next frame.
#pragma once

#include <cstdint>
#include <span>
#include <string>

#include "engine/rng.hpp"
#include "engine/table.hpp"

namespace cow {

// The slot's policy stream (exploration draws), seeded by the world when an episode starts from
// (run seed, episode id, rng_streams::kPolicy), so a policy's draws depend on neither the slot
// nor the batch.
inline constexpr ColumnKey<Rng> kPolicyRng{"policy_rng"};

class Policy {
 public:
  virtual ~Policy() = default;
  virtual const char* name() const = 0;
  // Adds the per-slot columns the policy keeps (once, when the world is built).
  virtual void addColumns(Table& table) = 0;
  // A new episode starts in `slot`.
  virtual void reset(Table& table, int32_t slot) = 0;
  // The run's goal texts, which kGoalIndex indexes: once, before the first episode.
  virtual void setGoals(std::span<const std::string> goals) { (void)goals; }
  // Writes kAction of every active slot; returns the number of slots processed.
  virtual int64_t act(Table& table) = 0;
  // True when act() reads every frame's CLIP image features (kClipFeatures): the run then
  // computes them (run/world.hpp).
  virtual bool readsClipFeatures() const { return false; }
  // True when act() reads the RGB frame (kRgb): the run then renders it.
  virtual bool readsRgb() const { return false; }
};

}  // namespace cow
