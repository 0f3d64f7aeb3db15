// The scene the benchmarks run on: a generated house (habitat-like, val split, house 0 unless
// told otherwise) with its real catalog models, and deterministic navigable poses in it.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "components/camera.hpp"
#include "components/pose.hpp"
#include "engine/table.hpp"
#include "scenes/episodes.hpp"
#include "scenes/navmesh.hpp"
#include "scenes/scene.hpp"

namespace cow::bench {

struct BenchHouse {
  Scene scene;
  NavMesh navmesh;
};

BenchHouse benchHouse(const std::string& preset = "habitat-like", int32_t index = 0);

// `count` navigable poses on the house's largest island with uniform yaw, from a fixed seed.
std::vector<Pose> benchPoses(const NavMesh& navmesh, int32_t count, uint64_t seed = 7);

// Gives `table` the render columns and every slot a pose (benchPoses, one per slot), active, in
// scene 0: the setup of a render measurement.
void addRenderSlots(const Camera& camera, const NavMesh& navmesh, Table& table);

// `count` ObjectNav episodes of the preset's categories in the house (goals seen by ray casting),
// from a fixed seed.
SampledEpisodes benchEpisodes(const BenchHouse& house, const std::string& preset, int32_t count);

}  // namespace cow::bench
