// Options several `cow` subcommands share: where the furniture catalogs are, and CLIP's weights,
// prompts and precision.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "engine/config.hpp"
#include "scenes/catalog.hpp"

namespace cow::tools {

struct CatalogOptions {
  std::string furniture_dir = CatalogPaths{}.furniture_dir.string();
};
// --furniture-dir (or $COW_FURNITURE_DIR).
void addCatalogOptions(CLI::App& command, CatalogOptions& options);
Catalog openCatalog(const CatalogOptions& options);

// --clip-weights, --prompts and --precision, bound to a LocalizerConfig.
void addClipOptions(CLI::App& command, LocalizerConfig& config);

}  // namespace cow::tools
