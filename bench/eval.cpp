// End-to-end throughput of the batched ObjectNav loop (render, failure check, odometry, oracle
// localizer, mapping, FBE policy, act, metrics) on a generated house: steps/s against batch
// size with each system's share of the tick, and the table's memory per slot. One JSON line
// per batch size. Usage: bench_eval [seconds per batch, default 3] [batches, default 1,16,64,256]
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <vector>

#include <nlohmann/json.hpp>

#include "bench/bench_scene.hpp"
#include "bench/bench_util.hpp"
#include "engine/config.hpp"
#include "engine/episode_stream.hpp"
#include "scenes/categories.hpp"
#include "scenes/episodes.hpp"
#include "systems/localize/oracle.hpp"
#include "systems/navigation.hpp"

int main(int argc, char** argv) {
  using namespace cow;
  const double seconds = argc > 1 ? std::atof(argv[1]) : 3.0;
  std::vector<int32_t> batches = {1, 16, 64, 256};
  if (argc > 2) {
    const auto parsed = bench::parseBatchList("bench_eval", argv[2]);
    if (!parsed) return 2;
    batches = *parsed;
  }
  const std::string preset = "habitat-like";
  const bench::BenchHouse house = bench::benchHouse(preset, 0);
  const RenderScene visibility_scene(house.scene);
  const VisibilityFn visible = visibilityByRays([&](Vec3f o, Vec3f d, float t_max) {
    return firstHitInstance(visibility_scene, o, d, t_max);
  });
  const SampledEpisodes sampled = sampleEpisodes(house.scene, house.navmesh, house.scene.name,
                                                 presetCategories(preset), visible, 1024, 1);
  const std::vector<ObjectNavEpisode>& episodes = sampled.episodes;
  std::printf("{\"bench\":\"eval_setup\",\"house\":\"%s\",\"episodes\":%zu}\n",
              house.scene.name.c_str(), episodes.size());

  for (int32_t batch : batches) {
    Config config = presetConfig(preset);
    config.batch_size = batch;
    NavigationSetup setup = navigationSetupFor(config);
    HouseLoader loader = [&](const std::string& scene_id) {
      auto loaded = std::make_unique<LoadedHouse>();
      loaded->scene_id = scene_id;
      loaded->scene = house.scene;
      loaded->render = std::make_unique<RenderScene>(loaded->scene);
      loaded->navmesh = std::make_unique<NavMesh>(NavMesh::build(loaded->scene));
      return loaded;
    };
    OracleLocalizer oracle;
    NavigationWorld world(setup, loader, oracle, setup.config.categories);
    std::vector<int64_t> ids(episodes.size());
    for (size_t i = 0; i < ids.size(); ++i) ids[i] = static_cast<int64_t>(i);
    EpisodeStream stream(ids, batch);
    const auto start_slots = [&] {
      for (int32_t slot : stream.fill()) {
        const ObjectNavEpisode& e = episodes[static_cast<size_t>(stream.episodeIn(slot))];
        world.start(slot, stream.episodeIn(slot), e,
                    sampled.goals_by_category.at(goalsKey(e.scene_id, e.object_category)));
      }
    };
    const auto tick = [&] {
      start_slots();
      world.tick();
      const int64_t stepped = stream.activeCount();
      for (int32_t slot = 0; slot < batch; ++slot)
        if (world.ended(slot)) {
          world.finish(slot, SuccessDefinition::kHabitat);
          stream.finish(slot);
        }
      return stepped;
    };
    tick();  // loads the house, warms the thread pool
    world.pipeline().resetTimings();
    int64_t steps = 0, ticks = 0;
    const double t0 = bench::now();
    while ((bench::now() - t0 < seconds || ticks < 10) && !stream.done()) {
      steps += tick();
      ++ticks;
    }
    const double elapsed = bench::now() - t0;
    int64_t bytes_per_slot = 0;
    for (const std::string& name : world.table().columnNames()) {
      const ColumnInfo& info = world.table().info(name);
      bytes_per_slot += info.elements_per_slot * static_cast<int64_t>(info.element_size);
    }
    nlohmann::json shares;
    const std::vector<StepTiming> timings = world.pipeline().timings();
    int64_t total_ns = 0;
    for (const StepTiming& t : timings) total_ns += t.total_ns;
    for (const StepTiming& t : timings)
      shares[t.name] =
          total_ns > 0 ? static_cast<double>(t.total_ns) / static_cast<double>(total_ns) : 0.0;
    nlohmann::json line = {{"bench", "eval"},
                           {"batch", batch},
                           {"ticks", ticks},
                           {"steps", steps},
                           {"steps_per_s", static_cast<double>(steps) / elapsed},
                           {"bytes_per_slot", bytes_per_slot},
                           {"share", shares}};
    std::printf("%s\n", line.dump().c_str());
    std::fflush(stdout);
  }
  return 0;
}
