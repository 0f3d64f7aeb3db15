// The procedural house generator: a seeded, deterministic furnished house (rooms, walls with
// doors, textured surfaces, catalog furniture and the benchmark objects of a preset), written
// as a HouseSpec. It reads only catalog metadata (item sizes, tile textures), never models.
#pragma once

#include <cstdint>
#include <span>
#include <string_view>

#include "scenes/catalog.hpp"
#include "scenes/categories.hpp"
#include "scenes/house.hpp"

namespace cow {

// Splits are disjoint seed ranges: house i of split S has seed houseSeedBase(S) + i, with
// train = 0, val = 1'000'000, test = 2'000'000 and 0 <= i < 1'000'000. The preset is mixed into
// the random stream, so habitat-like and robothor-like house i of a split differ.
inline constexpr int32_t kHousesPerSplit = 1'000'000;
uint64_t houseSeedBase(std::string_view split);  // throws cow::Error for an unknown split
uint64_t houseSeed(std::string_view split, int32_t index);

// The instances of the placed items' parts that the table lists for the spec's preset (a sofa's
// cushions...), numbered from `next` in item order.
void addSubmeshInstances(const CategoryTable& table, HouseSpec& spec, int32_t next);

// Presets: "habitat-like" (houses of ~80-150 m^2, 5-9 rooms, the 21 Habitat categories) and
// "robothor-like" (apartments of ~40-70 m^2, 3-5 rooms, several of the 12 RoboTHOR objects).
// Throws cow::Error for an unknown preset or split or an index out of range.
HouseSpec generateHouse(const Catalog& catalog, const CategoryTable& table, std::string_view preset,
                        std::string_view split, int32_t index);

// The same from the metadata alone; items the table names but `items` lacks are never placed.
HouseSpec generateHouse(std::span<const CatalogItem> items,
                        std::span<const Catalog::TileTexture> textures, const CategoryTable& table,
                        std::string_view preset, std::string_view split, int32_t index);

}  // namespace cow
