// Pieces several `cow` subcommands share: where the furniture catalogs are, and loading a house
// file into a scene.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "scenes/catalog.hpp"
#include "scenes/scene.hpp"
#include "systems/navigation.hpp"

namespace cow::tools {

struct CatalogOptions {
  std::string furniture_dir = CatalogPaths{}.furniture_dir.string();
};
// --furniture-dir (or $COW_FURNITURE_DIR).
void addCatalogOptions(CLI::App& command, CatalogOptions& options);
Catalog openCatalog(const CatalogOptions& options);

// The house specs (*.json) of a folder, sorted; cow::Error when it is not a folder or holds none.
std::vector<std::filesystem::path> houseFiles(const std::string& dir);

// Reads a house spec and builds its scene; errors name the file.
Scene loadHouseScene(const std::filesystem::path& house_file, const Catalog& catalog);

// Loads an episode's house from `houses_dir`/<scene id's file stem>.json: scene, render BVH and
// navmesh. The catalog must outlive the loader.
HouseLoader houseLoaderFor(const std::filesystem::path& houses_dir, const Catalog& catalog);

}  // namespace cow::tools
