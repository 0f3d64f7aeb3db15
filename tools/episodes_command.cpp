// cow episodes gen: sample ObjectNav episodes for a folder of house specs into a dataset in
// habitat-lab's layout; cow episodes stats: what a dataset holds (episodes, houses, categories,
// geodesic distances).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <map>
#include <memory>
#include <set>
#include <string>
#include <vector>

#include "engine/error.hpp"
#include "engine/rng.hpp"
#include "run/benchmark.hpp"
#include "run/houses.hpp"
#include "scenes/categories.hpp"
#include "scenes/episodes.hpp"
#include "scenes/house.hpp"
#include "scenes/house_generator.hpp"
#include "scenes/navmesh.hpp"
#include "scenes/scene_builder.hpp"
#include "systems/render.hpp"
#include "tools/commands.hpp"
#include "tools/common.hpp"

namespace cow::tools {
namespace {

namespace fs = std::filesystem;

struct GenOptions {
  std::string preset = "habitat-like";
  std::string split = "val";
  std::string houses;
  int32_t per_house = 50;
  uint64_t seed = 0;
  std::string out;
  CatalogOptions catalog;
};

void runGen(const GenOptions& options) {
  if (options.per_house < 1) throw Error("--per-house", "must be at least 1");
  prepareOutputFile(options.out, "--out");
  const std::vector<fs::path> files = houseFiles(options.houses);
  const Catalog catalog = openCatalog(options.catalog);
  const ObjectNavDataset dataset = generateEpisodes(catalog, files, options.preset, options.split,
                                                    options.per_house, options.seed);
  writeObjectNavDataset(options.out, dataset);
}

void runStats(const std::string& file) {
  const ObjectNavDataset dataset = readObjectNavDataset(file);
  struct Distances {
    int64_t n = 0;
    double sum = 0;
    float min = std::numeric_limits<float>::infinity(), max = 0;
    void add(float d) {
      ++n;
      sum += d;
      min = std::min(min, d);
      max = std::max(max, d);
    }
  };
  std::map<std::string, Distances> by_category;
  std::set<std::string> houses;
  Distances all;
  for (const ObjectNavEpisode& e : dataset.episodes) {
    houses.insert(e.scene_id);
    by_category[e.object_category].add(e.geodesic_distance);
    all.add(e.geodesic_distance);
  }
  size_t goals = 0, view_points = 0;
  for (const auto& [key, list] : dataset.goals_by_category) {
    goals += list.size();
    for (const ObjectGoal& g : list) view_points += g.view_points.size();
  }
  std::printf("episodes: %zu\nhouses: %zu\ngoals: %zu (%zu view points)\n\n",
              dataset.episodes.size(), houses.size(), goals, view_points);
  std::printf("%-20s %8s %9s %8s %8s\n", "category", "episodes", "mean m", "min m", "max m");
  auto row = [](const std::string& name, const Distances& d) {
    if (d.n == 0) {
      std::printf("%-20s %8d %9s %8s %8s\n", name.c_str(), 0, "-", "-", "-");
      return;
    }
    std::printf("%-20s %8lld %9.2f %8.2f %8.2f\n", name.c_str(), static_cast<long long>(d.n),
                d.sum / static_cast<double>(d.n), d.min, d.max);
  };
  for (const auto& [category, d] : by_category) row(category, d);
  row("all", all);
}

}  // namespace

void registerEpisodesCommand(CLI::App& app) {
  CLI::App* episodes =
      app.add_subcommand("episodes", "Sample ObjectNav episodes and describe datasets");
  episodes->require_subcommand(1);

  auto gen = std::make_shared<GenOptions>();
  CLI::App* gen_cmd = episodes->add_subcommand(
      "gen", "Sample episodes for every house spec in a folder (habitat-lab ObjectNav json.gz)");
  gen_cmd->add_option("--preset", gen->preset, "habitat-like or robothor-like: goal categories")
      ->capture_default_str();
  gen_cmd->add_option("--split", gen->split, "train, val or test: the houses' split")
      ->capture_default_str();
  gen_cmd->add_option("--houses", gen->houses, "Folder of house specs (cow scenes gen)")
      ->required();
  gen_cmd->add_option("--per-house", gen->per_house, "Episodes per house")->capture_default_str();
  gen_cmd->add_option("--seed", gen->seed, "Run seed, mixed with each house's own seed")
      ->capture_default_str();
  gen_cmd->add_option("--out", gen->out, "Dataset file (.json.gz compressed, .json plain)")
      ->required();
  addCatalogOptions(*gen_cmd, gen->catalog);
  gen_cmd->callback([gen] { runGen(*gen); });

  auto file = std::make_shared<std::string>();
  CLI::App* stats_cmd = episodes->add_subcommand(
      "stats", "Episodes, houses, episodes per category and geodesic distances of a dataset");
  stats_cmd->add_option("file", *file, "Dataset file (.json.gz or .json)")->required();
  stats_cmd->callback([file] { runStats(*file); });
}

}  // namespace cow::tools
