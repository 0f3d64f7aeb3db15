// The agent's discrete actions and what became of them. int32_t everywhere so the columns
// export as plain tensors.
#pragma once

#include <cstdint>

#include "engine/table.hpp"

namespace cow {

enum class Action : int32_t { kStop = 0, kMoveForward = 1, kTurnLeft = 2, kTurnRight = 3 };
inline constexpr int32_t kActionCount = 4;

// Chosen by the policy this tick, executed by the act system.
inline constexpr ColumnKey<int32_t> kAction{"action"};
// 1 when the executed action changed the true pose (act system); the field's "action success".
inline constexpr ColumnKey<int32_t> kActionSuccess{"action_success"};
// 1 when a MOVE_FORWARD hit an obstacle (slid along it or stayed put, per the collision mode).
inline constexpr ColumnKey<int32_t> kCollided{"collided"};
// 1 when failure_check judged from the depth images that the last action did nothing.
inline constexpr ColumnKey<int32_t> kActionFailed{"action_failed"};

}  // namespace cow
