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

}  // namespace cow::tools
