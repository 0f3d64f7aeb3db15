// Per-slot state of the sensor noise step (systems/sensor_noise.hpp).
#pragma once

#include <cstdint>

#include "engine/rng.hpp"
#include "engine/table.hpp"

namespace cow {

// The slot's sensor noise stream, seeded by (run seed, episode id, rng_streams::kSensor) when the
// episode starts, so a frame's noise depends on neither the slot nor the thread.
inline constexpr ColumnKey<Rng> kSensorRng{"sensor_rng"};

// The frame as rendered, before its noise, when the config keeps it (sensor_noise.keep_clean):
// the same shapes as kRgb [H, W, 3] and kDepth [H, W].
inline constexpr ColumnKey<uint8_t> kCleanRgb{"clean_rgb"};
inline constexpr ColumnKey<float> kCleanDepth{"clean_depth"};

}  // namespace cow
