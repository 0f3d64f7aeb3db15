// Catalog items that Sweet Home 3D lacks, built from code: a baseball bat (lathe profile).
// They live in catalog "procedural" with ids "cow#...".
#pragma once

#include <optional>
#include <vector>

#include "scenes/catalog.hpp"

namespace cow {

inline constexpr const char* kProceduralCatalog = "procedural";

std::vector<CatalogItem> proceduralItems();

// The fitted model of a procedural item (metres, bottom at y = 0, centred on X and Z);
// nullopt when `item` is not one of proceduralItems().
std::optional<Model> proceduralModel(const CatalogItem& item);

}  // namespace cow
