// What the camera sees, written by the render system for every active slot at its true pose.
// Each is an image column with per-slot shape [H, W] (row 0 = top of the image, column 0 = left).
#pragma once

#include <cstdint>

#include "engine/table.hpp"

namespace cow {

// [H, W, 3] uint8, RGB, sRGB-encoded.
inline constexpr ColumnKey<uint8_t> kRgb{"rgb"};
// [H, W] float32, metres along the optical axis (z-depth, not ray length); 0 where nothing is hit.
inline constexpr ColumnKey<float> kDepth{"depth"};
// An Instance::id as images hold it: 16 bits, so a house has at most kMaxInstanceId instances
// (render scenes refuse more).
using InstanceId = uint16_t;
inline constexpr int32_t kMaxInstanceId = 65535;
// [H, W] InstanceId of the surface seen; 0 where nothing is hit.
inline constexpr ColumnKey<InstanceId> kInstance{"instance"};
// Per slot, beside kRgb: 1 when the slot's frames get colour (someone reads its kRgb), 0 when
// they get depth and instance only (its kRgb is left as it was).
inline constexpr ColumnKey<int32_t> kRgbWanted{"rgb_wanted"};

// Which slots' frames get colour: none without kRgb, every slot without kRgbWanted, else the
// slots it marks. Render and the RGB noise ask the same question.
struct ColourSlots {
  bool any = false;
  const int32_t* wanted = nullptr;  // nullptr: every slot (when any)
  bool operator()(int32_t slot) const { return any && (wanted == nullptr || wanted[slot] != 0); }
};
inline ColourSlots colourSlots(const Table& table) {
  ColourSlots c;
  c.any = table.has(kRgb.name);
  if (c.any && table.has(kRgbWanted.name)) c.wanted = table.get(kRgbWanted).data();
  return c;
}

}  // namespace cow
