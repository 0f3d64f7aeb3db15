// The agent's RGB-D camera, one for the whole world (every slot's images have this shape).
// The camera sits camera_height above the pose's floor point and looks along forwardOf(yaw).
#pragma once

#include <cmath>
#include <cstdint>

namespace cow {

struct Camera {
  int32_t width = 224;                    // pixels
  int32_t height = 224;                   // pixels
  float hfov_rad = 1.57079632679489662f;  // horizontal field of view; vertical follows the aspect
  float camera_height = 0.88f;            // metres above the floor point of the pose
};
static_assert(sizeof(Camera) == 16);

// The pinhole model every system that casts or back-projects rays shares: at unit distance along
// the optical axis the image spans [-half_x, half_x] x [-half_y, half_y] (right, up), a pixel is
// step_x x step_y of it, and pixel (px, py) has its centre at
// ((px + 0.5) * step_x - half_x, half_y - (py + 0.5) * step_y). HFOV is horizontal.
struct ImagePlane {
  float half_x, half_y, step_x, step_y;
};

inline ImagePlane imagePlaneOf(const Camera& camera) {
  ImagePlane p{};
  p.half_x = std::tan(0.5f * camera.hfov_rad);
  p.half_y = p.half_x * static_cast<float>(camera.height) / static_cast<float>(camera.width);
  p.step_x = 2.0f * p.half_x / static_cast<float>(camera.width);
  p.step_y = 2.0f * p.half_y / static_cast<float>(camera.height);
  return p;
}

}  // namespace cow
