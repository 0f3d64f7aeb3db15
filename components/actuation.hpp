// Per-slot state of the action systems (act, failure_check, odometry) that no other system
// reads: the actuation noise stream, what act last executed, and failure_check's previous frame.
#pragma once

#include <cstdint>
#include <type_traits>

#include "engine/rng.hpp"
#include "engine/table.hpp"

namespace cow {

// The slot's actuation noise stream, seeded by (run seed, episode id, rng_streams::kActuation)
// when the episode starts, so its draws do not depend on the slot or the thread. The generator
// itself is the element (xoshiro state plus the Gaussian spare): it is a plain value.
static_assert(std::is_trivially_copyable_v<Rng>,
              "an Rng must be a plain value to live in a column");
inline constexpr ColumnKey<Rng> kActuationRng{"actuation_rng"};

// The action the act system integrated on the last tick (an Action value), or kNoAction when
// the episode has not executed one yet. failure_check and odometry judge and integrate this,
// not kAction, which the policy overwrites later in the tick.
inline constexpr int32_t kNoAction = -1;
inline constexpr ColumnKey<int32_t> kExecutedAction{"executed_action"};

// [H, W] float32, the depth image failure_check saw on the previous tick (same layout as kDepth).
inline constexpr ColumnKey<float> kPreviousDepth{"previous_depth"};
// [H, W] uint16, the same frame in the depth noise's disparity units (systems/sensor_noise.hpp),
// kept instead of kPreviousDepth when the frames come from the noise: half the memory.
inline constexpr ColumnKey<uint16_t> kPreviousDisparity{"previous_disparity"};
// 1 when the previous frame (kept or measured) is a frame of the current episode, 0 right after an
// episode starts.
inline constexpr ColumnKey<int32_t> kPreviousDepthValid{"previous_depth_valid"};

}  // namespace cow
