// What the localizer says about the current frame: per-pixel saliency for the goal text and
// whether it fired (the goal is believed to be in view).
#pragma once

#include <cstdint>

#include "engine/table.hpp"

namespace cow {

// [H, W] float32 in [0, 1], aligned with kRgb / kDepth.
inline constexpr ColumnKey<float> kSaliency{"saliency"};
// 1 when the localizer fired on this frame.
inline constexpr ColumnKey<int32_t> kLocalizerFired{"localizer_fired"};

}  // namespace cow
