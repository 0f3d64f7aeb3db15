#include "tools/common.hpp"

#include <algorithm>

#include "engine/error.hpp"

#include "scenes/house.hpp"
#include "scenes/scene_builder.hpp"

namespace cow::tools {

void addCatalogOptions(CLI::App& command, CatalogOptions& options) {
  command
      .add_option("--furniture-dir", options.furniture_dir,
                  "Folder of the Sweet Home 3D furniture catalogs (*.sh3f)")
      ->envname("COW_FURNITURE_DIR")
      ->capture_default_str();
}

Catalog openCatalog(const CatalogOptions& options) {
  CatalogPaths paths;
  paths.furniture_dir = options.furniture_dir;
  return Catalog::open(paths);
}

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

HouseLoader houseLoaderFor(const std::filesystem::path& houses_dir, const Catalog& catalog) {
  return [houses_dir, &catalog](const std::string& scene_id) {
    auto house = std::make_unique<LoadedHouse>();
    house->scene_id = scene_id;
    house->scene = loadHouseScene(
        houses_dir / (std::filesystem::path(scene_id).stem().string() + ".json"), catalog);
    house->render = std::make_unique<RenderScene>(house->scene);
    house->navmesh = std::make_unique<NavMesh>(NavMesh::build(house->scene));
    return house;
  };
}

}  // namespace cow::tools
