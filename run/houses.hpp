// Houses from a folder of house specs: listing them, building one's scene, and the loader a
// world uses to bring an episode's house into memory (scene, render BVH, navmesh).
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "run/world.hpp"
#include "scenes/catalog.hpp"
#include "scenes/scene.hpp"

namespace cow {

// The house specs (*.json) of a folder, sorted; cow::Error when it is not a folder or holds none.
std::vector<std::filesystem::path> houseFiles(const std::string& dir);

// Reads a house spec and builds its scene; errors name the file.
Scene loadHouseScene(const std::filesystem::path& house_file, const Catalog& catalog);

// A house ready for episodes from its scene: the render BVH and the navmesh built on it.
std::unique_ptr<LoadedHouse> prepareHouse(std::string scene_id, Scene scene);

// Loads an episode's house from `houses_dir`/<scene id's file stem>.json: scene, render BVH and
// navmesh. The catalog must outlive the loader.
HouseLoader houseLoaderFor(const std::filesystem::path& houses_dir, const Catalog& catalog);

}  // namespace cow
