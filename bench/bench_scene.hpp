// A synthetic furnished house for the benchmarks: a grid of box rooms joined by doorways, each
// with random boxes and spheres (about 300k triangles), built from a fixed seed.
#pragma once

#include <cstdint>
#include <vector>

#include "components/pose.hpp"
#include "scenes/scene.hpp"

namespace cow::bench {

Scene benchScene();

// `count` deterministic poses near the room centres of benchScene() (clear of its furniture),
// with uniformly random yaw.
std::vector<Pose> benchPoses(int32_t count, uint64_t seed = 7);

}  // namespace cow::bench
