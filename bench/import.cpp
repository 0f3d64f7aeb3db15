// Sweet Home 3D homes as houses: the time to import each example home (parse Home.xml, convert,
// the best of several runs), to build its scene and navmesh; then render throughput (RGB +
// depth + instance at 224 x 224, one batch size) on every imported house against the generated
// habitat-like val houses 0-4, alternating house by house so machine load hits both alike; and
// generated house 0 written as GLB and read back. Prints one JSON line per home, the GLB line,
// one per house rendered and a summary with the ratio.
// Usage: bench_import [seconds per house, default 1] [batch, default 64]
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include "bench/bench_scene.hpp"
#include "bench/bench_util.hpp"
#include "components/camera.hpp"
#include "components/episode.hpp"
#include "components/pose.hpp"
#include "engine/table.hpp"
#include "scenes/catalog.hpp"
#include "scenes/categories.hpp"
#include "scenes/glb_scene.hpp"
#include "scenes/house_generator.hpp"
#include "scenes/navmesh.hpp"
#include "scenes/scene_builder.hpp"
#include "scenes/sh3d_import.hpp"
#include "scenes/zip_archive.hpp"
#include "systems/render.hpp"

namespace {

using namespace cow;

struct Prepared {
  std::string name;
  bool imported = false;
  Scene scene;
  NavMesh navmesh;
};

// Frames per second of full renders of `house` at `batch` slots, over about `seconds`.
double renderFps(const Prepared& house, int32_t batch, double seconds) {
  const RenderScene render_scene(house.scene);
  const RenderScene* scenes[] = {&render_scene};
  const Camera camera;
  Table table(batch);
  bench::addRenderSlots(camera, house.navmesh, table);
  renderSystem(camera, scenes, table);  // warm caches and the thread pool
  double spent = 0;
  int64_t frames = 0;
  while (spent < seconds || frames < 4 * batch) {
    const double t0 = bench::now();
    renderSystem(camera, scenes, table);
    spent += bench::now() - t0;
    frames += batch;
  }
  return static_cast<double>(frames) / spent;
}

}  // namespace

int main(int argc, char** argv) {
  const double seconds = argc > 1 ? std::atof(argv[1]) : 1.0;
  const int32_t batch = argc > 2 ? std::atoi(argv[2]) : 64;
  if (!(seconds > 0) || batch < 1) {
    std::fprintf(stderr, "usage: bench_import [seconds per house] [batch]\n");
    return 2;
  }
  const Catalog catalog = Catalog::open();
  const CategoryTable table = CategoryTable::load();
  const std::filesystem::path jar = catalog.paths().application_jar;
  const ZipArchive zip(jar);

  std::vector<Prepared> houses;
  double import_total = 0;
  for (const std::string& member : sh3dExampleHomes(jar)) {
    const std::string name = std::filesystem::path(member).stem().string();
    const std::string xml = *zip.read(member);
    Sh3dImportOptions options;
    options.source = name + ".xml";
    // Parse and convert: the best of 5 (the first also reads the catalogue's metadata).
    double best = 1e9;
    Sh3dImport imported;
    for (int run = 0; run < 5; ++run) {
      const double t0 = bench::now();
      imported = importSh3dHome(parseSh3dHome(xml, name), catalog, table, options);
      best = std::min(best, bench::now() - t0);
    }
    import_total += best;
    double build_s = 0, navmesh_s = 0;
    size_t triangles = 0;
    for (const HouseSpec& spec : imported.houses) {
      const double t0 = bench::now();
      Scene scene = buildScene(spec, catalog);
      const double t1 = bench::now();
      NavMesh navmesh = NavMesh::build(scene);
      build_s += t1 - t0;
      navmesh_s += bench::now() - t1;
      triangles += scene.mesh.triangles.size();
      houses.push_back({spec.source, true, std::move(scene), std::move(navmesh)});
    }
    std::printf(
        "{\"bench\":\"sh3d_import\",\"home\":\"%s\",\"houses\":%zu,\"import_ms\":%.2f,"
        "\"build_scene_ms\":%.1f,\"navmesh_ms\":%.1f,\"triangles\":%zu}\n",
        name.c_str(), imported.houses.size(), 1e3 * best, 1e3 * build_s, 1e3 * navmesh_s,
        triangles);
    std::fflush(stdout);
  }
  const size_t imported_count = houses.size();
  for (int32_t i = 0; i < 5; ++i) {
    Scene scene = buildScene(generateHouse(catalog, table, "habitat-like", "val", i), catalog);
    NavMesh navmesh = NavMesh::build(scene);
    houses.push_back({scene.name, false, std::move(scene), std::move(navmesh)});
  }
  {  // A generated house as GLB and back (the largest of the imports a run may meet).
    const Scene& scene = houses[imported_count].scene;
    const std::filesystem::path glb =
        std::filesystem::temp_directory_path() / "cow-bench-import.glb";
    const double t0 = bench::now();
    writeGlb(scene, glb);
    const double t1 = bench::now();
    const Scene back = readGlb(glb);
    const double t2 = bench::now();
    std::printf(
        "{\"bench\":\"glb\",\"house\":\"%s\",\"triangles\":%zu,\"textures\":%zu,"
        "\"export_s\":%.3f,\"read_s\":%.3f,\"megabytes\":%.1f}\n",
        scene.name.c_str(), back.mesh.triangles.size(), back.textures.size(), t1 - t0, t2 - t1,
        static_cast<double>(std::filesystem::file_size(glb)) / 1e6);
    std::filesystem::remove(glb);
    std::fflush(stdout);
  }

  // Imported and generated houses in turn: i-th imported, i-th generated (cycling), ...
  std::vector<double> fps(houses.size(), 0);
  std::vector<int> runs(houses.size(), 0);
  const size_t generated_count = houses.size() - imported_count;
  for (size_t i = 0; i < imported_count; ++i)
    for (const size_t h : {i, imported_count + i % generated_count}) {
      fps[h] += renderFps(houses[h], batch, seconds);
      ++runs[h];
    }
  for (size_t h = 0; h < houses.size(); ++h) fps[h] /= std::max(runs[h], 1);
  double imported_sum = 0, generated_sum = 0, imported_tris = 0, generated_tris = 0;
  for (size_t i = 0; i < houses.size(); ++i) {
    const size_t tris = houses[i].scene.mesh.triangles.size();
    std::printf(
        "{\"bench\":\"render_house\",\"house\":\"%s\",\"imported\":%s,\"batch\":%d,"
        "\"triangles\":%zu,\"render_fps\":%.1f}\n",
        houses[i].name.c_str(), houses[i].imported ? "true" : "false", batch, tris, fps[i]);
    (houses[i].imported ? imported_sum : generated_sum) += fps[i];
    (houses[i].imported ? imported_tris : generated_tris) += static_cast<double>(tris);
  }
  const double imported_fps = imported_sum / static_cast<double>(imported_count);
  const double generated_fps = generated_sum / static_cast<double>(generated_count);
  std::printf(
      "{\"bench\":\"sh3d_summary\",\"homes_import_ms\":%.2f,\"batch\":%d,"
      "\"imported_render_fps\":%.1f,\"generated_render_fps\":%.1f,\"imported_over_generated\":%.3f,"
      "\"imported_mean_triangles\":%.0f,\"generated_mean_triangles\":%.0f}\n",
      1e3 * import_total, batch, imported_fps, generated_fps, imported_fps / generated_fps,
      imported_tris / static_cast<double>(imported_count),
      generated_tris / static_cast<double>(generated_count));
  return 0;
}
