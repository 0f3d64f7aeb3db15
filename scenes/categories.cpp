#include "scenes/categories.hpp"

#include <algorithm>
#include <array>
#include <cstdlib>
#include <fstream>
#include <set>

#include "engine/config.hpp"
#include "engine/error.hpp"

namespace cow {
namespace {

// The benchmark vocabularies are the engine presets' (engine/config.cpp), kept alive here as
// views for the table's lookups.
struct Vocabulary {
  std::vector<std::string> names;
  std::vector<std::string_view> views;
  explicit Vocabulary(std::string_view preset) : names(presetConfig(preset).categories) {
    views.assign(names.begin(), names.end());
  }
};
const Vocabulary& habitatVocabulary() {
  static const Vocabulary vocabulary("habitat-like");
  return vocabulary;
}
const Vocabulary& robothorVocabulary() {
  static const Vocabulary vocabulary("robothor-like");
  return vocabulary;
}

// Every placement the generator knows (scenes/house_generator.cpp); "-" is a part placed only
// with its host item.
constexpr std::array<std::string_view, 56> kRoles = {"-",
                                                     "appliance",
                                                     "armchair",
                                                     "bath_mat",
                                                     "bath_sink",
                                                     "bathtub",
                                                     "bed",
                                                     "bench",
                                                     "bookcase",
                                                     "clothes_rack",
                                                     "coffee_table",
                                                     "counter",
                                                     "cupboard",
                                                     "decor",
                                                     "desk",
                                                     "dining_chair",
                                                     "dining_table",
                                                     "dresser",
                                                     "filing_cabinet",
                                                     "fireplace",
                                                     "floor_lamp",
                                                     "floor_object",
                                                     "floor_plant",
                                                     "folded_clothes",
                                                     "fridge",
                                                     "garbage_can",
                                                     "gym",
                                                     "island",
                                                     "kitchen_sink",
                                                     "kitchen_tall",
                                                     "kitchen_upper",
                                                     "microwave",
                                                     "monitor",
                                                     "nightstand",
                                                     "office_chair",
                                                     "photo_frame",
                                                     "piano",
                                                     "pouf",
                                                     "radiator",
                                                     "rug",
                                                     "shelves",
                                                     "shower",
                                                     "small_plant",
                                                     "sofa",
                                                     "stool",
                                                     "surface_object",
                                                     "table_lamp",
                                                     "toilet",
                                                     "towel",
                                                     "towel_surface",
                                                     "tv",
                                                     "tv_stand",
                                                     "tv_unit",
                                                     "wall_picture",
                                                     "wall_tv",
                                                     "wardrobe"};

std::vector<std::string> splitTabs(const std::string& line) {
  std::vector<std::string> out;
  size_t start = 0;
  while (true) {
    const size_t tab = line.find('\t', start);
    out.push_back(line.substr(start, tab == std::string::npos ? std::string::npos : tab - start));
    if (tab == std::string::npos) break;
    start = tab + 1;
  }
  return out;
}

std::vector<std::string> splitCommas(const std::string& s) {
  std::vector<std::string> out;
  size_t start = 0;
  while (start <= s.size()) {
    const size_t comma = s.find(',', start);
    const size_t end = comma == std::string::npos ? s.size() : comma;
    out.push_back(s.substr(start, end - start));
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  return out;
}

template <size_t N>
bool contains(const std::array<std::string_view, N>& list, std::string_view s) {
  return std::find(list.begin(), list.end(), s) != list.end();
}
bool contains(std::span<const std::string_view> list, std::string_view s) {
  return std::find(list.begin(), list.end(), s) != list.end();
}

}  // namespace

std::string_view presetSet(std::string_view preset) {
  if (preset == "habitat-like" || preset == kSh3dExamplesPreset) return "habitat";
  if (preset == "robothor-like") return "robothor";
  throw Error(std::string(preset),
              "unknown preset (expected habitat-like, robothor-like or sh3d-examples)");
}

std::span<const std::string_view> presetCategories(std::string_view preset) {
  if (presetSet(preset) == "habitat") return habitatVocabulary().views;
  return robothorVocabulary().views;
}

CategoryTable CategoryTable::load(const std::filesystem::path& file) {
  std::ifstream in(file);
  if (!in) throw Error(file.string(), "cannot open the category table");
  CategoryTable table;
  table.file_ = file;
  std::string line;
  int32_t number = 0;
  bool header_seen = false;
  std::set<std::pair<std::string, std::string>> whole_items;  // (set, item id)
  while (std::getline(in, line)) {
    ++number;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty() || line[0] == '#') continue;
    const std::string where = file.string() + ":" + std::to_string(number);
    const std::vector<std::string> cols = splitTabs(line);
    if (!header_seen) {
      const std::vector<std::string> expected = {"set",     "category", "role",
                                                 "item_id", "selector", "parts"};
      if (cols != expected)
        throw Error(where, "header must be: set category role item_id selector parts (tabs)");
      header_seen = true;
      continue;
    }
    if (cols.size() != 6)
      throw Error(where, "expected 6 tab-separated columns, found " + std::to_string(cols.size()));
    CategoryEntry e;
    e.set = cols[0];
    e.category = cols[1] == "-" ? "" : cols[1];
    e.role = cols[2];
    e.item_id = cols[3];
    e.selector = cols[4] == "-" ? "" : cols[4];
    e.line = number;
    if (e.set == "habitat") {
      if (!contains(habitatVocabulary().views, e.category))
        throw Error(where, "'" + cols[1] + "' is not a Habitat category");
    } else if (e.set == "robothor") {
      if (!contains(robothorVocabulary().views, e.category))
        throw Error(where, "'" + cols[1] + "' is not a RoboTHOR category");
    } else if (e.set == "furnish") {
      if (!e.category.empty()) throw Error(where, "furnish rows have no category (use -)");
    } else {
      throw Error(where, "unknown set '" + e.set + "' (expected habitat, robothor or furnish)");
    }
    if (!contains(kRoles, e.role)) throw Error(where, "unknown role '" + e.role + "'");
    if (e.item_id.empty() || e.item_id.find('#') == std::string::npos)
      throw Error(where, "item id '" + e.item_id + "' is not of the form catalog#name");
    if (e.selector.empty()) {
      if (cols[5] != "-") throw Error(where, "a whole item has no parts (use -)");
      if (e.role == "-") throw Error(where, "a whole item needs a role");
      if (!whole_items.insert({e.set, e.item_id}).second)
        throw Error(where, "item '" + e.item_id + "' is listed twice in set " + e.set);
    } else {
      if (e.selector != "og" && e.selector != "mtl")
        throw Error(where, "selector must be -, og or mtl, not '" + e.selector + "'");
      if (e.set == "furnish") throw Error(where, "furnish rows are whole items");
      e.parts = splitCommas(cols[5]);
      for (const std::string& p : e.parts)
        if (p.empty() || p == "-") throw Error(where, "a sub-mesh row needs its part names");
    }
    table.entries_.push_back(std::move(e));
  }
  if (!header_seen) throw Error(file.string(), "no header line (empty category table)");
  for (std::string_view preset : {"habitat-like", "robothor-like"}) {
    for (std::string_view category : presetCategories(preset)) {
      if (table.items(preset, category).empty())
        throw Error(file.string(), "category '" + std::string(category) + "' of " +
                                       std::string(preset) + " has no item");
    }
  }
  return table;
}

std::span<const std::string_view> CategoryTable::categories(std::string_view preset) const {
  return presetCategories(preset);
}

std::vector<const CategoryEntry*> CategoryTable::items(std::string_view preset,
                                                       std::string_view category) const {
  const std::string_view set = presetSet(preset);
  const auto cats = presetCategories(preset);
  if (std::find(cats.begin(), cats.end(), category) == cats.end())
    throw Error(std::string(category), "not a category of " + std::string(preset));
  std::vector<const CategoryEntry*> out;
  for (const CategoryEntry& e : entries_)
    if (e.set == set && e.category == category) out.push_back(&e);
  return out;
}

std::vector<const CategoryEntry*> CategoryTable::byRole(std::string_view set,
                                                        std::string_view role) const {
  std::vector<const CategoryEntry*> out;
  for (const CategoryEntry& e : entries_)
    if (e.set == set && e.role == role) out.push_back(&e);
  return out;
}

std::string_view CategoryTable::categoryOf(std::string_view preset,
                                           std::string_view item_id) const {
  const std::string_view set = presetSet(preset);
  for (const CategoryEntry& e : entries_)
    if (e.set == set && e.whole() && e.item_id == item_id) return e.category;
  return {};
}

std::vector<const CategoryEntry*> CategoryTable::parts(std::string_view preset,
                                                       std::string_view item_id) const {
  const std::string_view set = presetSet(preset);
  std::vector<const CategoryEntry*> out;
  for (const CategoryEntry& e : entries_)
    if (e.set == set && !e.whole() && e.item_id == item_id) out.push_back(&e);
  return out;
}

}  // namespace cow
