// cow scenes gen: write procedurally generated house specs (or import the Sweet Home 3D
// example homes); cow scenes import: Sweet Home 3D homes as house specs; cow scenes export-glb
// and import-glb: houses as glTF binary and GLB scenes (with HM3D annotations) as houses;
// cow scenes stats: what a folder of houses holds (rooms, area, instances per category,
// triangles).
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "engine/error.hpp"
#include "engine/log.hpp"
#include "run/houses.hpp"
#include "scenes/categories.hpp"
#include "scenes/glb_scene.hpp"
#include "scenes/house.hpp"
#include "scenes/house_generator.hpp"
#include "scenes/navmesh.hpp"
#include "scenes/scene_builder.hpp"
#include "scenes/sh3d_import.hpp"
#include "tools/commands.hpp"
#include "tools/common.hpp"

namespace cow::tools {
namespace {

namespace fs = std::filesystem;

struct GenOptions {
  std::string preset = "habitat-like";
  std::string split = "val";
  int32_t count = 1;
  int32_t start = 0;
  std::string out;
  CatalogOptions catalog;
};

std::string houseFileName(const std::string& preset, const std::string& split, int32_t index) {
  char buffer[128];
  std::snprintf(buffer, sizeof buffer, "%s_%s_%04d.json", preset.c_str(), split.c_str(), index);
  return buffer;
}

double millisecondsSince(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

void printImported(const std::string& name, const Sh3dImport& imported,
                   const std::vector<fs::path>& files, double ms) {
  std::printf("%s: %s (%.0f ms)\n", name.c_str(), describeImport(imported).c_str(), ms);
  if (const std::string unknown = unknownPiecesWarning(imported); !unknown.empty())
    logWarning(name + ": " + unknown);
  for (size_t k = 0; k < files.size(); ++k) {
    const HouseSpec& spec = imported.houses[k];
    std::printf("  %s: %s%zu rooms, %zu walls, %zu items, %d instances\n",
                files[k].string().c_str(),
                imported.levels[k].empty() ? "" : ("level '" + imported.levels[k] + "', ").c_str(),
                spec.rooms.size(), spec.walls.size(), spec.items.size(), spec.maxInstance());
  }
}

void runGen(const GenOptions& options) {
  if (options.count < 1) throw Error("--count", "must be at least 1");
  const Catalog catalog = openCatalog(options.catalog);
  const CategoryTable table = CategoryTable::load();
  prepareOutputDir(options.out, "--out");
  if (options.preset == kSh3dExamplesPreset) {
    // The example homes are what they are: all of them, one split.
    const auto t0 = std::chrono::steady_clock::now();
    const std::vector<ImportedHome> homes =
        writeSh3dExampleHouses(catalog, table, catalog.paths().application_jar, options.out);
    size_t houses = 0;
    for (const ImportedHome& home : homes) {
      printImported(home.name, home.imported, home.files, 1e3 * home.seconds);
      houses += home.files.size();
    }
    std::printf("%zu houses from %zu example homes (%.0f ms)\n", houses, homes.size(),
                millisecondsSince(t0));
    return;
  }
  for (int32_t i = options.start; i < options.start + options.count; ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    const HouseSpec spec = generateHouse(catalog, table, options.preset, options.split, i);
    const fs::path path = fs::path(options.out) / houseFileName(options.preset, options.split, i);
    writeHouse(path, spec);
    std::printf("%s: %zu rooms, %zu items, %d instances (%.0f ms)\n", path.string().c_str(),
                spec.rooms.size(), spec.items.size(), spec.maxInstance(), millisecondsSince(t0));
  }
}

struct ImportOptions {
  std::vector<std::string> files;
  std::string preset = "habitat-like";
  std::string split = "val";
  int32_t start = 0;
  std::string out;
  CatalogOptions catalog;
};

// Each home's houses take the next indices, so the houses of one folder never share one.
void runImport(const ImportOptions& options) {
  const Catalog catalog = openCatalog(options.catalog);
  const CategoryTable table = CategoryTable::load();
  // Every file is read before anything is written: a bad one leaves the folder as it was.
  std::vector<Sh3dHome> homes;
  for (const std::string& file : options.files) homes.push_back(readSh3dHome(file));
  prepareOutputDir(options.out, "--out");
  int32_t next = options.start;
  for (size_t i = 0; i < homes.size(); ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    const fs::path file = options.files[i];
    Sh3dImportOptions import;
    import.preset = options.preset;
    import.split = options.split;
    import.first_index = next;
    import.source = file.filename().string();
    const Sh3dImport imported = importSh3dHome(homes[i], catalog, table, import);
    const std::vector<fs::path> files =
        writeImportedHouses(imported, file.stem().string(), options.out);
    printImported(file.string(), imported, files, millisecondsSince(t0));
    next += static_cast<int32_t>(imported.houses.size());
  }
}

struct ExportGlbOptions {
  std::string house;
  std::string out;
  CatalogOptions catalog;
};

void runExportGlb(const ExportGlbOptions& options) {
  if (fs::path(options.out).extension() != ".glb")
    throw Error("--out", "'" + options.out + "' must end in .glb");
  const Catalog catalog = openCatalog(options.catalog);
  const auto t0 = std::chrono::steady_clock::now();
  const Scene scene = buildScene(readHouse(options.house), catalog);
  writeGlb(scene, options.out);
  size_t with_category = 0;
  for (const Instance& i : scene.instances) with_category += i.category.empty() ? 0 : 1;
  std::printf(
      "%s: %zu triangles, %zu instances (%zu with a category), %zu materials, %zu "
      "textures (%.0f ms)\n",
      options.out.c_str(), scene.mesh.triangles.size(), scene.instances.size(), with_category,
      scene.materials.size(), scene.textures.size(), millisecondsSince(t0));
}

struct ImportGlbOptions {
  std::string file;
  std::string semantic;
  std::string out;
};

// A GLB scene (and its annotations) as a house: the same GLB with every instance and category
// in its nodes, which loads without the annotation files.
void runImportGlb(const ImportGlbOptions& options) {
  const fs::path file = options.file;
  std::optional<GlbAnnotations> annotations;
  if (!options.semantic.empty()) {
    const fs::path objects = options.semantic;
    std::string base = objects.filename().string();
    if (!base.ends_with(".semantic.txt"))
      throw Error("--semantic", "'" + options.semantic + "' must be an X.semantic.txt file");
    base.resize(base.size() - 4);  // "X.semantic"
    annotations = GlbAnnotations{objects, objects.parent_path() / (base + ".glb")};
  } else {
    annotations = annotationsBeside(file);
  }
  const auto t0 = std::chrono::steady_clock::now();
  const Scene scene = readGlb(file, annotations);
  prepareOutputDir(options.out, "--out");
  const fs::path out = fs::path(options.out) / (file.stem().string() + ".glb");
  writeGlb(scene, out);
  std::map<std::string, int32_t> per_category;
  for (const Instance& i : scene.instances)
    if (!i.category.empty()) ++per_category[i.category];
  const std::string from = annotations            ? "objects from " + annotations->objects.string()
                           : per_category.empty() ? "no annotations: no goals"
                                                  : "instances and categories from its nodes";
  std::printf("%s: %zu triangles, %zu instances, %s (%.0f ms)\n", out.string().c_str(),
              scene.mesh.triangles.size(), scene.instances.size(), from.c_str(),
              millisecondsSince(t0));
  for (const auto& [category, n] : per_category) std::printf("  %-20s %d\n", category.c_str(), n);
}

struct StatsOptions {
  std::string dir;
  CatalogOptions catalog;
};

void runStats(const StatsOptions& options) {
  const std::vector<fs::path> files = houseFiles(options.dir);

  const Catalog catalog = openCatalog(options.catalog);
  std::map<std::string, int32_t> totals;  // instances per category over all houses
  std::map<std::string, int32_t> houses_with;
  int64_t triangles = 0;
  double area = 0;
  size_t rooms = 0;
  std::printf("%-32s %5s %8s %9s %10s %7s %7s %9s\n", "house", "rooms", "area m2", "instances",
              "triangles", "nav m2", "islands", "reachable");
  size_t unreachable_houses = 0;
  for (const fs::path& file : files) {
    const Scene scene = loadHouseScene(file, catalog);
    float house_area = 0;
    for (const Room& room : scene.rooms) house_area += room.area;
    std::map<std::string, int32_t> seen;
    for (const Instance& inst : scene.instances)
      if (!inst.category.empty()) ++seen[inst.category];
    for (const auto& [category, n] : seen) {
      totals[category] += n;
      ++houses_with[category];
    }
    // Every room should be reachable from every other on foot (one navmesh island).
    const NavMesh navmesh = NavMesh::build(scene);
    const RoomsReachability reach = roomsReachable(scene, navmesh);
    size_t reachable = 0;
    for (const RoomReachability& room : reach.rooms) reachable += room.reachable ? 1 : 0;
    unreachable_houses += reachable == reach.rooms.size() ? 0 : 1;
    std::printf("%-32s %5zu %8.1f %9zu %10zu %7.1f %7d %6zu/%zu\n",
                file.filename().string().c_str(), scene.rooms.size(), house_area,
                scene.instances.size(), scene.mesh.triangles.size(), navmesh.navigableArea(),
                navmesh.islandCount(), reachable, reach.rooms.size());
    triangles += static_cast<int64_t>(scene.mesh.triangles.size());
    area += house_area;
    rooms += scene.rooms.size();
  }
  std::printf("%-32s %5zu %8.1f %9s %10lld\n", "total", rooms, area, "",
              static_cast<long long>(triangles));
  std::printf("houses with a room not reachable on the navmesh: %zu\n\n", unreachable_houses);
  std::printf("%-20s %9s %7s\n", "category", "instances", "houses");
  for (const auto& [category, n] : totals)
    std::printf("%-20s %9d %4d/%zu\n", category.c_str(), n, houses_with[category], files.size());
}

}  // namespace

void registerScenesCommand(CLI::App& app) {
  CLI::App* scenes = app.add_subcommand("scenes", "Generate or import houses and describe them");
  scenes->require_subcommand(1);

  auto gen = std::make_shared<GenOptions>();
  CLI::App* gen_cmd = scenes->add_subcommand("gen", "Generate furnished house specs (JSON)");
  gen_cmd
      ->add_option("--preset", gen->preset,
                   "habitat-like, robothor-like, or sh3d-examples (imports the 9 example homes)")
      ->capture_default_str();
  gen_cmd->add_option("--split", gen->split, "train, val or test (disjoint seed ranges)")
      ->capture_default_str();
  gen_cmd->add_option("--count", gen->count, "How many houses")->capture_default_str();
  gen_cmd->add_option("--start", gen->start, "Index of the first house in the split")
      ->capture_default_str();
  gen_cmd->add_option("--out", gen->out, "Output folder")->required();
  addCatalogOptions(*gen_cmd, gen->catalog);
  gen_cmd->callback([gen] { runGen(*gen); });

  auto import = std::make_shared<ImportOptions>();
  CLI::App* import_cmd = scenes->add_subcommand(
      "import", "Sweet Home 3D homes (.sh3d or Home.xml) as house specs, one per navigable level");
  import_cmd->add_option("files", import->files, "Homes to import")->required();
  import_cmd
      ->add_option("--preset", import->preset,
                   "Categories and rules: habitat-like or robothor-like")
      ->capture_default_str();
  import_cmd->add_option("--split", import->split, "train, val or test")->capture_default_str();
  import_cmd->add_option("--start", import->start, "Index of the first house in the split")
      ->capture_default_str();
  import_cmd->add_option("--out", import->out, "Output folder")->required();
  addCatalogOptions(*import_cmd, import->catalog);
  import_cmd->callback([import] { runImport(*import); });

  auto glb = std::make_shared<ExportGlbOptions>();
  CLI::App* glb_cmd = scenes->add_subcommand(
      "export-glb", "A house as glTF 2.0 binary: one node per instance, its category in extras");
  glb_cmd->add_option("house", glb->house, "House spec (.json)")->required();
  glb_cmd->add_option("--out", glb->out, "Output file (.glb)")->required();
  addCatalogOptions(*glb_cmd, glb->catalog);
  glb_cmd->callback([glb] { runExportGlb(*glb); });

  auto import_glb = std::make_shared<ImportGlbOptions>();
  CLI::App* import_glb_cmd = scenes->add_subcommand(
      "import-glb", "A GLB scene (Y up, metres), with HM3D-style annotations, as a house (.glb)");
  import_glb_cmd->add_option("file", import_glb->file, "GLB scene")->required();
  import_glb_cmd->add_option("--semantic", import_glb->semantic,
                             "X.semantic.txt (its X.semantic.glb beside it); default: the ones "
                             "beside the scene, if any");
  import_glb_cmd->add_option("--out", import_glb->out, "Output folder")->required();
  import_glb_cmd->callback([import_glb] { runImportGlb(*import_glb); });

  auto stats = std::make_shared<StatsOptions>();
  CLI::App* stats_cmd =
      scenes->add_subcommand("stats", "Rooms, area, instances per category and triangles");
  stats_cmd->add_option("dir", stats->dir, "Folder of house specs or GLB scenes")->required();
  addCatalogOptions(*stats_cmd, stats->catalog);
  stats_cmd->callback([stats] { runStats(*stats); });
}

}  // namespace cow::tools
