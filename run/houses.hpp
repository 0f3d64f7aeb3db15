// Houses from a folder of house specs: listing them, building one's scene, and the loader a
// world uses to bring an episode's house into memory (scene, render BVH, navmesh).
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include <functional>
#include <memory>

#include "scenes/catalog.hpp"
#include "scenes/navmesh.hpp"
#include "scenes/scene.hpp"
#include "systems/render.hpp"

namespace cow {

// The house specs (*.json) and GLB scenes (*.glb, not their *.semantic.glb) of a folder,
// sorted; cow::Error when it is not a folder or holds none.
std::vector<std::filesystem::path> houseFiles(const std::string& dir);

// Reads a house spec and builds its scene, or reads a GLB scene (a .glb file, with the HM3D
// annotations beside it when there are: scenes/glb_scene.hpp); errors name the file.
Scene loadHouseScene(const std::filesystem::path& house_file, const Catalog& catalog);

// A house ready for episodes: its scene, render BVH and navmesh.
struct LoadedHouse {
  std::string scene_id;
  Scene scene;
  std::unique_ptr<RenderScene> render;
  std::unique_ptr<NavMesh> navmesh;
};

// The render BVH and the navmesh (for the agent `body`) built on a scene; `ahead`: for a house
// prepared ahead (its phases on the trace's tracks for those).
std::unique_ptr<LoadedHouse> prepareHouse(std::string scene_id, Scene scene,
                                          const NavMeshParams& body, bool ahead = false);

// The house an episode's scene id names: `houses_dir`/<its file name less .glb or .json>.json,
// or .glb when only that exists (a Habitat scene id "hm3d/val/.../TEEsavR23oF.basis.glb" names
// TEEsavR23oF.basis.json or TEEsavR23oF.basis.glb).
std::filesystem::path houseFileFor(const std::filesystem::path& houses_dir,
                                   const std::string& scene_id);

// The scene of an episode's house, from its houseFileFor (a world's HouseLoader). The catalog
// must outlive the loader.
std::function<Scene(const std::string& scene_id)> houseLoaderFor(
    const std::filesystem::path& houses_dir, const Catalog& catalog);

}  // namespace cow
