#include "run/houses.hpp"

#include <algorithm>

#include "engine/error.hpp"
#include "scenes/house.hpp"
#include "scenes/scene_builder.hpp"

namespace cow {

std::vector<std::filesystem::path> houseFiles(const std::string& dir) {
  if (!std::filesystem::is_directory(dir)) throw Error(dir, "not a directory");
  std::vector<std::filesystem::path> files;
  for (const auto& entry : std::filesystem::directory_iterator(dir))
    if (entry.is_regular_file() && entry.path().extension() == ".json")
      files.push_back(entry.path());
  std::sort(files.begin(), files.end());
  if (files.empty()) throw Error(dir, "holds no house specs (*.json)");
  return files;
}

Scene loadHouseScene(const std::filesystem::path& house_file, const Catalog& catalog) {
  return buildScene(readHouse(house_file), catalog);
}

std::unique_ptr<LoadedHouse> prepareHouse(std::string scene_id, Scene scene,
                                          const NavMeshParams& body) {
  auto house = std::make_unique<LoadedHouse>();
  house->scene_id = std::move(scene_id);
  house->scene = std::move(scene);
  house->render = std::make_unique<RenderScene>(house->scene);
  house->navmesh = std::make_unique<NavMesh>(NavMesh::build(house->scene, body));
  return house;
}

std::filesystem::path houseFileFor(const std::filesystem::path& houses_dir,
                                   const std::string& scene_id) {
  return houses_dir / (std::filesystem::path(scene_id).stem().string() + ".json");
}

std::function<Scene(const std::string& scene_id)> houseLoaderFor(
    const std::filesystem::path& houses_dir, const Catalog& catalog) {
  return [houses_dir, &catalog](const std::string& scene_id) {
    return loadHouseScene(houseFileFor(houses_dir, scene_id), catalog);
  };
}

}  // namespace cow
