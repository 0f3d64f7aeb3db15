// Turns a house spec into the Scene the engine renders and navigates: floors, ceilings and walls
// with door openings (tile-textured), and every placed catalog model in world coordinates with
// its own instance id (sub-mesh parts get theirs).
#pragma once

#include <cstdint>

#include "scenes/catalog.hpp"
#include "scenes/house.hpp"
#include "scenes/scene.hpp"

namespace cow {

// Models that fail to load are skipped with a warning; their instances keep their id and
// category but have no triangles (empty bounds). Triangles of materials with opacity < 0.3
// (window glass) are left out. Throws cow::Error for a spec that contradicts itself.
Scene buildScene(const HouseSpec& spec, const Catalog& catalog);

// FNV-1a over positions, uvs, triangles, materials and instance ids: equal for equal meshes.
uint64_t meshChecksum(const SceneMesh& mesh);

}  // namespace cow
