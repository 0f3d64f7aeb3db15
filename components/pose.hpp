// Where an agent stands: a point on the floor (the navmesh) and a heading. Yaw 0 looks along
// -Z; positive yaw turns left (counter-clockwise seen from above, about +Y), so the forward
// direction is (-sin yaw, 0, -cos yaw). The camera sits camera_height above `position`.
#pragma once

#include <cmath>

#include "engine/math.hpp"
#include "engine/table.hpp"

namespace cow {

struct Pose {
  Vec3f position;
  float yaw = 0;  // radians
};
static_assert(sizeof(Pose) == 16);

inline Vec3f forwardOf(float yaw) { return {-std::sin(yaw), 0.0f, -std::cos(yaw)}; }

inline constexpr ColumnKey<Pose> kTruePose{"true_pose"};

}  // namespace cow
