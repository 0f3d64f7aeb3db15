#include "run/houses.hpp"

#include <oneapi/tbb/parallel_invoke.h>

#include <algorithm>

#include "engine/error.hpp"
#include "engine/trace.hpp"
#include "scenes/glb_scene.hpp"
#include "scenes/house.hpp"
#include "scenes/scene_builder.hpp"

namespace cow {

std::vector<std::filesystem::path> houseFiles(const std::string& dir) {
  if (!std::filesystem::is_directory(dir)) throw Error(dir, "not a directory");
  std::vector<std::filesystem::path> files;
  for (const auto& entry : std::filesystem::directory_iterator(dir)) {
    const std::filesystem::path& p = entry.path();
    // A scan's semantic mesh (X.semantic.glb) annotates X.glb; it is no house of its own.
    const bool scan = p.extension() == ".glb" && p.stem().extension() != ".semantic";
    if (entry.is_regular_file() && (p.extension() == ".json" || scan)) files.push_back(p);
  }
  std::sort(files.begin(), files.end());
  if (files.empty()) throw Error(dir, "holds no house specs (*.json) or GLB scenes (*.glb)");
  return files;
}

Scene loadHouseScene(const std::filesystem::path& house_file, const Catalog& catalog) {
  if (house_file.extension() == ".glb") return readGlb(house_file, annotationsBeside(house_file));
  return buildScene(readHouse(house_file), catalog);
}

std::unique_ptr<LoadedHouse> prepareHouse(std::string scene_id, Scene scene,
                                          const NavMeshParams& body, bool ahead) {
  const int32_t house_track = ahead ? TraceRecorder::kHouseAheadTrack : TraceRecorder::kHouseTrack;
  const int32_t navmesh_track =
      ahead ? TraceRecorder::kNavmeshAheadTrack : TraceRecorder::kNavmeshTrack;
  auto house = std::make_unique<LoadedHouse>();
  house->scene_id = std::move(scene_id);
  house->scene = std::move(scene);
  // The two read the scene only, and side by side (the navmesh is built on one thread). The
  // medium-quality BVH builds in less than half the high one's time, traces as fast, and finds
  // the same hits to within a float's last bit on a few pixels in 10^4 (bench_render), which the
  // built-in benchmarks' results do not see.
  tbb::parallel_invoke(
      [&] {
        const TraceScope span("render scene", house_track);
        house->render =
            std::make_unique<RenderScene>(house->scene, BvhQuality::kMedium, house_track);
      },
      [&] {
        const TraceScope span("navmesh", navmesh_track);
        house->navmesh = std::make_unique<NavMesh>(NavMesh::build(house->scene, body));
      });
  return house;
}

std::filesystem::path houseFileFor(const std::filesystem::path& houses_dir,
                                   const std::string& scene_id) {
  // The scene id's file name less a .glb or .json: "TEEsavR23oF.basis" stays whole.
  const std::filesystem::path name = std::filesystem::path(scene_id).filename();
  const std::string stem = name.extension() == ".glb" || name.extension() == ".json"
                               ? name.stem().string()
                               : name.string();
  const std::filesystem::path spec = houses_dir / (stem + ".json"),
                              glb = houses_dir / (stem + ".glb");
  std::error_code ec;
  return !std::filesystem::exists(spec, ec) && std::filesystem::exists(glb, ec) ? glb : spec;
}

std::function<Scene(const std::string& scene_id)> houseLoaderFor(
    const std::filesystem::path& houses_dir, const Catalog& catalog) {
  return [houses_dir, &catalog](const std::string& scene_id) {
    return loadHouseScene(houseFileFor(houses_dir, scene_id), catalog);
  };
}

}  // namespace cow
