// The category table: which catalog items (or sub-meshes of them) stand for each benchmark
// category of a preset, and which furniture the house generator places to furnish rooms.
// Loaded from data/categories.tsv; see that file's header for the columns.
#pragma once

#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "engine/data_dir.hpp"

namespace cow {

// The benchmark categories of a preset, in their canonical order ("habitat-like": 21 Habitat
// categories, "robothor-like": 12 RoboTHOR categories). Throws cow::Error for an unknown preset.
std::span<const std::string_view> presetCategories(std::string_view preset);

// One row of the table.
struct CategoryEntry {
  std::string set;       // "habitat", "robothor" or "furnish"
  std::string category;  // benchmark category; "" for furnish rows
  std::string role;      // how the generator places it ("bed", "surface_object"...); "-": part only
  std::string item_id;   // catalog item id
  std::string selector;  // "" for the whole item, "og" (OBJ object/group) or "mtl" (material)
  std::vector<std::string> parts;  // exact group or material names of a sub-mesh; empty if whole
  int32_t line = 0;                // 1-based line in the file, for messages
  bool whole() const { return selector.empty(); }
};

class CategoryTable {
 public:
  // Reads and checks the table: known sets, categories and roles, sub-mesh rows with parts, no
  // item listed twice as a whole in one set, every category of both presets with an item.
  // Throws cow::Error naming the file and line.
  static CategoryTable load(const std::filesystem::path& file);
  static CategoryTable load() { return load(dataDir() / "categories.tsv"); }

  const std::filesystem::path& file() const { return file_; }
  const std::vector<CategoryEntry>& entries() const { return entries_; }

  // The benchmark categories of a preset (same as presetCategories).
  std::span<const std::string_view> categories(std::string_view preset) const;

  // Rows of a preset's category (whole items and sub-meshes), in file order. Throws cow::Error
  // for an unknown preset or category.
  std::vector<const CategoryEntry*> items(std::string_view preset, std::string_view category) const;

  // Rows of a set ("habitat", "robothor", "furnish") with a given role, in file order.
  std::vector<const CategoryEntry*> byRole(std::string_view set, std::string_view role) const;

  // The category a whole item has in a preset, "" when it is in none.
  std::string_view categoryOf(std::string_view preset, std::string_view item_id) const;

  // The sub-mesh rows of an item in a preset (its parts that are instances of their own).
  std::vector<const CategoryEntry*> parts(std::string_view preset, std::string_view item_id) const;

 private:
  std::filesystem::path file_;
  std::vector<CategoryEntry> entries_;
};

// The preset of Sweet Home 3D's example homes (scenes/sh3d_import.hpp): its houses are
// imported, never generated, with the habitat-like categories and rules.
inline constexpr std::string_view kSh3dExamplesPreset = "sh3d-examples";

// "habitat-like" and "sh3d-examples" -> "habitat", "robothor-like" -> "robothor"; throws
// cow::Error otherwise.
std::string_view presetSet(std::string_view preset);

}  // namespace cow
