// Tests of the category table (scenes/categories.hpp) on data/categories.tsv and on small
// malformed tables.
#include "scenes/categories.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdlib>
#include <fstream>
#include <set>

#include "engine/error.hpp"
#include "scenes/catalog.hpp"

namespace cow {
namespace {

namespace fs = std::filesystem;

const CategoryTable& table() {
  static const CategoryTable t = CategoryTable::load();
  return t;
}

const Catalog& catalog() {
  static const Catalog c = [] {
    CatalogPaths paths;
    paths.cache_dir = "/dev/null/no-model-cache";
    return Catalog::open(paths);
  }();
  return c;
}

// Writes `body` under the standard header to a temp file and returns its path.
fs::path writeTable(const std::string& name, const std::string& body, bool header = true) {
  const fs::path p =
      fs::temp_directory_path() / ("cow-categories-" + std::to_string(::getpid()) + "-" + name);
  std::ofstream out(p);
  if (header) out << "# a comment\nset\tcategory\trole\titem_id\tselector\tparts\n";
  out << body;
  return p;
}

// A valid body: one whole item for every category of both presets.
std::string completeBody() {
  std::string body;
  for (std::string_view c : presetCategories("habitat-like"))
    body += "habitat\t" + std::string(c) + "\tsofa\tx#" + std::string(c) + "\t-\t-\n";
  for (std::string_view c : presetCategories("robothor-like"))
    body += "robothor\t" + std::string(c) + "\tsurface_object\tx#" + std::string(c) + "\t-\t-\n";
  return body;
}

void expectLoadError(const std::string& name, const std::string& body, const std::string& what) {
  const fs::path p = writeTable(name, body);
  try {
    CategoryTable::load(p);
    ADD_FAILURE() << "no error for " << name;
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(p.string()), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
  }
  fs::remove(p);
}

TEST(Categories, PresetsHaveTheBenchmarkVocabularies) {
  EXPECT_EQ(presetCategories("habitat-like").size(), 21u);
  EXPECT_EQ(presetCategories("robothor-like").size(), 12u);
  const auto h = presetCategories("habitat-like");
  EXPECT_NE(std::find(h.begin(), h.end(), "chest_of_drawers"), h.end());
  EXPECT_NE(std::find(h.begin(), h.end(), "gym_equipment"), h.end());
  const auto r = presetCategories("robothor-like");
  EXPECT_NE(std::find(r.begin(), r.end(), "BaseballBat"), r.end());
  EXPECT_THROW(presetCategories("mp3d-like"), Error);
}

TEST(Categories, EveryCategoryHasAnItemInTheCatalog) {
  for (std::string_view preset : {"habitat-like", "robothor-like"}) {
    for (std::string_view c : table().categories(preset)) {
      int in_catalog = 0;
      for (const CategoryEntry* e : table().items(preset, c))
        if (catalog().find(e->item_id) != nullptr) ++in_catalog;
      EXPECT_GE(in_catalog, 1) << preset << " " << c;
    }
  }
}

TEST(Categories, EveryListedItemExistsInTheCatalog) {
  for (const CategoryEntry& e : table().entries())
    EXPECT_NE(catalog().find(e.item_id), nullptr)
        << table().file().string() << ":" << e.line << " " << e.item_id;
}

TEST(Categories, FurnishingCoversTheNonGoalFurniture) {
  for (std::string_view role :
       {"floor_lamp", "table_lamp", "bookcase", "fridge", "appliance", "rug"})
    EXPECT_FALSE(table().byRole("furnish", role).empty()) << role;
}

TEST(Categories, LooksUpItemsAndParts) {
  EXPECT_EQ(table().categoryOf("habitat-like", "eTeks#plant"), "plant");
  EXPECT_EQ(table().categoryOf("robothor-like", "eTeks#plant"), "HousePlant");
  EXPECT_EQ(table().categoryOf("habitat-like", "eTeks#flatTV"), "tv_monitor");
  EXPECT_EQ(table().categoryOf("robothor-like", "eTeks#bed"), "");  // a bed is no RoboTHOR object
  const auto parts = table().parts("habitat-like", "eTeks#sofa2");
  ASSERT_EQ(parts.size(), 1u);
  EXPECT_EQ(parts[0]->category, "cushion");
  EXPECT_EQ(parts[0]->selector, "og");
  EXPECT_EQ(parts[0]->parts, (std::vector<std::string>{"LeftPillow", "RightPillow"}));
  // A bowl of apples is two RoboTHOR objects: the apples and the bowl.
  std::set<std::string> cats;
  for (const CategoryEntry* e : table().parts("robothor-like", "Scopia#apples"))
    cats.insert(e->category);
  EXPECT_EQ(cats, (std::set<std::string>{"Apple", "Bowl"}));
  EXPECT_THROW(table().items("habitat-like", "Mug"), Error);
}

TEST(Categories, DataDirFollowsTheEnvironment) {
  const char* old = std::getenv("COW_DATA_DIR");
  const std::string saved = old ? old : "";
  ::setenv("COW_DATA_DIR", "/some/where", 1);
  EXPECT_EQ(dataDir(), fs::path("/some/where"));
  if (old)
    ::setenv("COW_DATA_DIR", saved.c_str(), 1);
  else
    ::unsetenv("COW_DATA_DIR");
  EXPECT_TRUE(fs::exists(dataDir() / "categories.tsv"));
}

TEST(Categories, CompleteSmallTableLoads) {
  const fs::path p = writeTable("ok", completeBody());
  const CategoryTable t = CategoryTable::load(p);
  EXPECT_EQ(t.entries().size(), 33u);
  EXPECT_EQ(t.entries()[0].line, 3);
  fs::remove(p);
}

TEST(Categories, BadTablesNameFileAndLine) {
  const std::string ok = completeBody();
  expectLoadError("cat", ok + "habitat\tspoon\tsofa\tx#y\t-\t-\n", ":36: 'spoon' is not a Habitat");
  expectLoadError("role", ok + "habitat\tchair\tthrone\tx#y\t-\t-\n", ":36: unknown role");
  expectLoadError("cols", ok + "habitat\tchair\tsofa\n", ":36: expected 6 tab-separated columns");
  expectLoadError("twice", ok + "habitat\tchair\tsofa\tx#chair\t-\t-\n",
                  ":36: item 'x#chair' is listed twice");
  expectLoadError("sel", ok + "habitat\tcushion\t-\tx#sofa\tgroup\ta\n", ":36: selector must be");
  expectLoadError("parts", ok + "habitat\tcushion\t-\tx#sofa\tog\t-\n",
                  ":36: a sub-mesh row needs");
  expectLoadError("set", ok + "ai2thor\tMug\tsofa\tx#y\t-\t-\n", ":36: unknown set");
  std::string missing;  // no Vase
  for (std::string_view c : presetCategories("habitat-like"))
    missing += "habitat\t" + std::string(c) + "\tsofa\tx#" + std::string(c) + "\t-\t-\n";
  for (std::string_view c : presetCategories("robothor-like"))
    if (c != "Vase")
      missing +=
          "robothor\t" + std::string(c) + "\tsurface_object\tx#" + std::string(c) + "\t-\t-\n";
  expectLoadError("missing", missing, "category 'Vase' of robothor-like has no item");
  const fs::path no_header = writeTable("nohead", "habitat\tchair\tsofa\tx#y\t-\t-\n", false);
  EXPECT_THROW(CategoryTable::load(no_header), Error);
  fs::remove(no_header);
  EXPECT_THROW(CategoryTable::load("/nonexistent/categories.tsv"), Error);
}

}  // namespace
}  // namespace cow
