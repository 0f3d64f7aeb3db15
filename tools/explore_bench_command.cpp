// cow explore-bench: CLIP on Wheels' exploration benchmark. From 3 random navigable starts per
// house, the FBE explorer runs 250 steps with a goal it can never see; reported are the distinct
// 0.125 m cells the agent visited and its action success, with and without failure checking.
#include <cstdio>
#include <filesystem>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include "components/episode.hpp"
#include "components/pose.hpp"
#include "engine/config.hpp"
#include "engine/error.hpp"
#include "engine/rng.hpp"
#include "engine/threads.hpp"
#include "run/benchmark.hpp"
#include "run/evaluator.hpp"
#include "run/houses.hpp"
#include "run/localizer_setup.hpp"
#include "run/world.hpp"
#include "scenes/navmesh.hpp"
#include "systems/localize/oracle.hpp"
#include "systems/policy/learned.hpp"
#include "tools/commands.hpp"
#include "tools/common.hpp"

namespace cow::tools {
namespace {

namespace fs = std::filesystem;

struct ExploreOptions {
  std::string preset = "habitat-like";
  std::string houses;  // empty: the preset's built-in benchmark houses
  int32_t starts = 3;
  int32_t steps = 250;
  int32_t batch = 64;
  int32_t threads = 0;
  uint64_t seed = 0;
  std::string explorer = "fbe";
  std::string clip_weights;  // a clip-backbone explorer's model; empty: the cache's default
  CatalogOptions catalog;
};

// A goal text no instance has: the localizer never fires, so the agent only explores.
const std::string kNoGoal = "(nothing)";
constexpr float kVisitCell = 0.125f;  // metres, the paper's grid of visited positions

struct StartPose {
  std::string scene_id;
  Pose pose;
};

struct Outcome {
  double visited = 0;         // mean distinct cells per run
  double action_success = 0;  // mean per run
  int64_t runs = 0;
};

std::map<std::string, Outcome> explore(const NavigationSetup& setup, const HouseLoader& loader,
                                       const std::vector<StartPose>& starts, Policy& explorer,
                                       ClipFeatureSystem* clip_features) {
  OracleLocalizer never_fires;
  NavigationWorld world(setup, loader, never_fires, {kNoGoal}, &explorer, clip_features);
  std::vector<ObjectNavEpisode> episodes(starts.size());
  std::vector<EpisodeToRun> runs;
  for (size_t i = 0; i < starts.size(); ++i) {
    ObjectNavEpisode& episode = episodes[i];
    episode.episode_id = std::to_string(i);
    episode.scene_id = starts[i].scene_id;
    episode.start_position = starts[i].pose.position;
    episode.start_yaw = starts[i].pose.yaw;
    episode.object_category = kNoGoal;
    runs.push_back({static_cast<int64_t>(i), &episode, {}});
  }
  std::vector<std::set<std::pair<int32_t, int32_t>>> visited(static_cast<size_t>(world.capacity()));
  std::map<std::string, Outcome> by_house;
  EvaluatorObserver observer;
  observer.started = [&](int32_t slot) { visited[static_cast<size_t>(slot)].clear(); };
  observer.simulated = [&] {  // where each action took the agent
    const auto active = world.table().get(kActive);
    const auto poses = world.table().get(kTruePose);
    for (int32_t slot = 0; slot < world.capacity(); ++slot) {
      if (active[slot] == 0) continue;
      const Vec3f p = poses[slot].position;
      visited[static_cast<size_t>(slot)].insert(
          {static_cast<int32_t>(std::floor(p.x / kVisitCell)),
           static_cast<int32_t>(std::floor(p.z / kVisitCell))});
    }
  };
  observer.finished = [&](int32_t slot, const EpisodeResult& result) {
    Outcome& o = by_house[starts[static_cast<size_t>(result.index)].scene_id];
    o.visited += static_cast<double>(visited[static_cast<size_t>(slot)].size());
    o.action_success += result.action_success_rate;
    ++o.runs;
  };
  Evaluator(world, std::move(runs), {}, observer).run();
  for (auto& [house, o] : by_house) {
    o.visited /= static_cast<double>(o.runs);
    o.action_success /= static_cast<double>(o.runs);
  }
  return by_house;
}

void run(const ExploreOptions& options) {
  if (options.starts < 1) throw Error("--starts", "must be at least 1");
  if (options.steps < 1) throw Error("--steps", "must be at least 1");
  Config config = presetConfig(options.preset);
  config.batch_size = options.batch;
  config.threads = options.threads;
  config.max_steps = options.steps;
  config.seed = options.seed;
  setConfigValue(config, "explorer", options.explorer, "--explorer");
  if (config.explorer == "python")
    throw Error("--explorer", "python is the explorer of cow.evaluate (a Python policy function)");
  if (config.batch_size < 1) throw Error("--batch", "must be at least 1");
  const ThreadLimit thread_limit(config.threads);
  // Before any house is loaded: a bad network file ends the run here. Both runs share it (a
  // policy keeps nothing between episodes).
  const std::unique_ptr<Policy> explorer =
      makeExplorer(navigationSetupFor(config), config.batch_size);
  if (const auto* learned = dynamic_cast<const LearnedExplorer*>(explorer.get());
      learned != nullptr && learned->network().navigator())
    throw Error(learned->network().path().string(),
                "is a navigator (STOP is among its actions): explore-bench measures explorers; "
                "run it with cow eval");
  // A clip-backbone explorer reads every frame's CLIP image features: no localizer runs a model
  // here, so they come from --clip-weights.
  std::unique_ptr<ClipStack> clip;
  std::unique_ptr<ClipFeatureSystem> clip_features;
  if (explorer->readsClipFeatures()) {
    LocalizerConfig clip_config = config.localizer;
    clip_config.weights = options.clip_weights;
    clip = loadClip(clip_config);
    clip_features = std::make_unique<ClipFeatureSystem>(clip->model);
  }
  const Catalog catalog = openCatalog(options.catalog);
  const fs::path houses_dir = options.houses.empty()
                                  ? defaultBenchmark(catalog, options.preset).houses
                                  : fs::path(options.houses);
  const std::vector<fs::path> files = houseFiles(houses_dir.string());

  const HouseLoader loader = houseLoaderFor(houses_dir, catalog);
  // Starts: uniform navigable points of each house's largest island, uniform heading, from a
  // stream per (seed, house) so a house's starts do not depend on the others.
  std::vector<StartPose> starts;
  for (size_t h = 0; h < files.size(); ++h) {
    const std::string scene_id = files[h].stem().string();
    const Scene scene = loadHouseScene(files[h], catalog);
    const NavMesh navmesh = NavMesh::build(scene);
    NavQuery query(navmesh);
    Rng rng(config.seed, static_cast<int64_t>(h), rngPurpose("explore-bench starts"));
    for (int32_t k = 0; k < options.starts; ++k) {
      const std::optional<Vec3f> p =
          query.randomPoint([&] { return rng.uniformFloat(); }, navmesh.largestIsland());
      if (!p) throw Error(files[h].string(), "has no navigable floor");
      starts.push_back({scene_id, {*p, static_cast<float>(rng.uniform(-kPi, kPi))}});
    }
  }

  NavigationSetup setup = navigationSetupFor(config);
  setup.rgb_readers = RgbReaders::kNone;  // no videos; CLIP features bring colour back
  setup.failure_check = true;
  const auto with_check = explore(setup, loader, starts, *explorer, clip_features.get());
  setup.failure_check = false;
  const auto without_check = explore(setup, loader, starts, *explorer, clip_features.get());

  std::printf("# Exploration: %d steps from %d starts per house (%s, explorer %s)\n\n",
              options.steps, options.starts, config.preset.c_str(), config.explorer.c_str());
  std::printf(
      "| House | Visited cells, failure check | Action success (%%) | Visited cells, none | "
      "Action success (%%) |\n|---|--:|--:|--:|--:|\n");
  Outcome mean_with, mean_without;
  for (const auto& [house, w] : with_check) {
    const Outcome& wo = without_check.at(house);
    std::printf("| %s | %.1f | %.1f | %.1f | %.1f |\n", house.c_str(), w.visited,
                100.0 * w.action_success, wo.visited, 100.0 * wo.action_success);
    mean_with.visited += w.visited / static_cast<double>(with_check.size());
    mean_with.action_success += w.action_success / static_cast<double>(with_check.size());
    mean_without.visited += wo.visited / static_cast<double>(with_check.size());
    mean_without.action_success += wo.action_success / static_cast<double>(with_check.size());
  }
  std::printf("| mean | %.1f | %.1f | %.1f | %.1f |\n", mean_with.visited,
              100.0 * mean_with.action_success, mean_without.visited,
              100.0 * mean_without.action_success);
}

}  // namespace

void registerExploreBenchCommand(CLI::App& app) {
  auto options = std::make_shared<ExploreOptions>();
  CLI::App* cmd = app.add_subcommand(
      "explore-bench",
      "Exploration benchmark: cells visited in 250 steps, with and without failure checking");
  cmd->add_option("--preset", options->preset, "habitat-like or robothor-like")
      ->capture_default_str();
  cmd->add_option("--houses", options->houses,
                  "Folder of house specs (default: the built-in benchmark's)");
  cmd->add_option("--starts", options->starts, "Random starts per house")->capture_default_str();
  cmd->add_option("--steps", options->steps, "Steps per run")->capture_default_str();
  cmd->add_option("--batch", options->batch, "Runs stepped together")->capture_default_str();
  cmd->add_option("--threads", options->threads, "Worker threads (0: all cores)")
      ->capture_default_str();
  cmd->add_option("--seed", options->seed, "Seed of the start poses and actuation noise")
      ->capture_default_str();
  cmd->add_option("--explorer", options->explorer,
                  "fbe, random (the baseline explorer) or learned:FILE (the network "
                  "cow.learn.export wrote to FILE)")
      ->capture_default_str();
  cmd->add_option("--clip-weights", options->clip_weights,
                  "CLIP weights (safetensors) for a clip-backbone explorer's image features "
                  "(default: the cache's, see tools/get-clip-weights)");
  addCatalogOptions(*cmd, options->catalog);
  cmd->callback([options] { run(*options); });
}

}  // namespace cow::tools
