#include "bench/bench_scene.hpp"

#include <optional>

#include "components/episode.hpp"
#include "engine/rng.hpp"
#include "scenes/catalog.hpp"
#include "scenes/categories.hpp"
#include "scenes/house_generator.hpp"
#include "scenes/scene_builder.hpp"
#include "systems/render.hpp"

namespace cow::bench {

BenchHouse benchHouse(const std::string& preset, int32_t index) {
  const Catalog catalog = Catalog::open();
  Scene scene =
      buildScene(generateHouse(catalog, CategoryTable::load(), preset, "val", index), catalog);
  NavMesh navmesh = NavMesh::build(scene);
  return {std::move(scene), std::move(navmesh)};
}

SampledEpisodes benchEpisodes(const BenchHouse& house, const std::string& preset, int32_t count) {
  const RenderScene visibility_scene(house.scene);
  const VisibilityFn visible = visibilityByRays([&](Vec3f o, Vec3f d, float t_max) {
    return firstHitInstance(visibility_scene, o, d, t_max);
  });
  return sampleEpisodes(house.scene, house.navmesh, house.scene.name, presetCategories(preset),
                        visible, count, 1);
}

std::vector<Pose> benchPoses(const NavMesh& navmesh, int32_t count, uint64_t seed) {
  NavQuery query(navmesh);
  Rng rng(seed);
  std::vector<Pose> poses;
  while (static_cast<int32_t>(poses.size()) < count) {
    const std::optional<Vec3f> p =
        query.randomPoint([&] { return rng.uniformFloat(); }, navmesh.largestIsland());
    COW_ASSERT(p.has_value());
    poses.push_back({*p, static_cast<float>(rng.uniform(0.0, 2.0 * kPi))});
  }
  return poses;
}

void addRenderSlots(const Camera& camera, const NavMesh& navmesh, Table& table) {
  addRenderColumns(camera, table);
  auto poses = table.add(kTruePose);
  auto active = table.add(kActive);
  table.add(kSceneIndex);
  const std::vector<Pose> chosen = benchPoses(navmesh, table.capacity());
  for (int32_t s = 0; s < table.capacity(); ++s) {
    poses[s] = chosen[s];
    active[s] = 1;
  }
}

}  // namespace cow::bench
