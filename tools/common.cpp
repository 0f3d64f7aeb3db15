#include "tools/common.hpp"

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

Scene loadHouseScene(const std::filesystem::path& house_file, const Catalog& catalog) {
  return buildScene(readHouse(house_file), catalog);
}

}  // namespace cow::tools
