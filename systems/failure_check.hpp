// The failure_check system: judges from two consecutive depth images whether the last
// MOVE_FORWARD did nothing (the agent ran into something), as a real robot without bump
// sensors would have to. odometry skips the actions it flags.
#pragma once

#include <cstdint>

#include "engine/config.hpp"
#include "engine/table.hpp"

namespace cow {

// Adds kPreviousDepth (the same per-slot shape as kDepth, which must be there already),
// kPreviousDepthValid and, when missing, kActionFailed and kExecutedAction.
void addFailureCheckColumns(Table& table);

// Starts a slot's episode: no previous frame, so its first frame is never judged failed, and
// no executed action yet (kExecutedAction = kNoAction, as resetActuationStream sets it too).
void resetFailureCheck(Table& table, int32_t slot);

// For every active slot (kActive; absent: all): when the slot has a previous frame and its
// kExecutedAction is MOVE_FORWARD, the mean and the (population) standard deviation of
// |D_t - D_{t-1}| over the pixels valid in both images (depth > 0) are computed; both strictly
// below config.failure_threshold_m give kActionFailed = 1. Anything else gives 0: no previous
// frame, no valid pixel in common, or a turn or STOP. Turns are never judged: rotating in place
// cannot be blocked in either collision mode, and a turn in front of a close wall changes the
// z-depth by only a few centimetres (0.3 m becomes 0.35 m after 30 degrees), so judging it
// could only produce false failures. Then D_t becomes the slot's previous frame. Sums are in
// double in pixel order within the slot, so the result does not depend on threads or batch.
void failureCheckSystem(const Config& config, Table& table);

}  // namespace cow
