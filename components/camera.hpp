// The agent's RGB-D camera, one for the whole world (every slot's images have this shape).
// The camera sits camera_height above the pose's floor point and looks along forwardOf(yaw).
#pragma once

#include <cstdint>

namespace cow {

struct Camera {
  int32_t width = 224;                    // pixels
  int32_t height = 224;                   // pixels
  float hfov_rad = 1.57079632679489662f;  // horizontal field of view; vertical follows the aspect
  float camera_height = 0.88f;            // metres above the floor point of the pose
};
static_assert(sizeof(Camera) == 16);

}  // namespace cow
