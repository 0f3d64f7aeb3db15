// The failure_check system: judges from two consecutive depth images whether the last
// MOVE_FORWARD did nothing (the agent ran into something), as a real robot without bump
// sensors would have to. odometry skips the actions it flags.
#pragma once

#include <cstddef>
#include <cstdint>

#include "engine/config.hpp"
#include "engine/table.hpp"

namespace cow {

// The change between two depth images over a block of kDepthChangeRows image rows: the sum
// and sum of squares of |D_t - D_{t-1}| over the pixels valid in both (depth > 0), in double
// and in pixel order, and how many there are. A frame's blocks, summed in order, judge it.
inline constexpr int32_t kDepthChangeRows = 4;
struct DepthChange {
  // (The sums apart: side by side, the compiler packs them into one register, and the loop
  // that makes them runs at half speed.)
  double sum = 0, count = 0, sum_sq = 0;
};
static_assert(sizeof(DepthChange) == 3 * sizeof(double));

// The change over `n` pixels of the new frame `now` against the previous `before`.
DepthChange depthChange(const float* now, const float* before, size_t n);

// [ceil(H / kDepthChangeRows)] DepthChange: the slot's last frame against the one before it,
// measured by render as it replaces the frame, where nothing changes depth after render (no
// depth noise): then no copy of the previous frame is kept.
inline constexpr ColumnKey<DepthChange> kDepthChange{"depth_change"};

// Where failure_check finds the previous frame it compares a frame with.
enum class PreviousFrame {
  kCopied,            // kPreviousDepth, a copy of the frame: any depth
  kDisparity,         // kPreviousDisparity: frames the depth noise gave, in 16 bits
  kMeasuredByRender,  // none kept: render measures the change (nothing changes depth after it)
};

// Adds kPreviousDepthValid and, when missing, kActionFailed and kExecutedAction; and the
// previous frame's column: kPreviousDepth or kPreviousDisparity (the per-slot shape of kDepth,
// which must be there already), or kDepthChange.
void addFailureCheckColumns(Table& table, PreviousFrame previous = PreviousFrame::kCopied);

// Starts a slot's episode: no previous frame, so its first frame is never judged failed, and
// no executed action yet (kExecutedAction = kNoAction, as resetActuationStream sets it too).
void resetFailureCheck(Table& table, int32_t slot);

// Whether failure_check judges the slot's frame this tick: it has a previous frame and its
// kExecutedAction is MOVE_FORWARD.
bool judgesDepthChange(const Table& table, int32_t slot);

// For every active slot (kActive; absent: all): when the slot has a previous frame and its
// kExecutedAction is MOVE_FORWARD, the mean and the (population) standard deviation of
// |D_t - D_{t-1}| over the pixels valid in both images (depth > 0) are computed (from
// kDepthChange when render measured it, else from the kept frame, block by block); both strictly
// below config.failure_threshold_m give kActionFailed = 1. Anything else gives 0: no previous
// frame, no valid pixel in common, or a turn or STOP. Turns are never judged: rotating in place
// cannot be blocked in either collision mode, and a turn in front of a close wall changes the
// z-depth by only a few centimetres (0.3 m becomes 0.35 m after 30 degrees), so judging it
// could only produce false failures. Then D_t becomes the slot's previous frame (kept in
// kPreviousDepth or kPreviousDisparity, when there is one; a frame kPreviousDisparity cannot
// hold is a programming error). Sums are in double in pixel order within a block of
// rows, and the blocks summed in order, so the result does not depend on threads or batch.
void failureCheckSystem(const Config& config, Table& table);

}  // namespace cow
