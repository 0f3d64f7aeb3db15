// Sampling ObjectNav datasets for folders of house specs (cow episodes gen), and the built-in
// benchmark cow eval runs when given no dataset: generated once into the cache directory.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "scenes/catalog.hpp"
#include "scenes/episodes.hpp"

namespace cow {

// `per_house` episodes for each house spec in `house_files` (all of `preset` and `split`),
// numbered 0.. in file order; prints one line per house with its rejections. A house's episodes
// depend only on it and `run_seed`, not on the other houses.
ObjectNavDataset generateEpisodes(const Catalog& catalog,
                                  const std::vector<std::filesystem::path>& house_files,
                                  const std::string& preset, const std::string& split,
                                  int32_t per_house, uint64_t run_seed);

// The built-in episodes of a preset's split: kDefaultBenchmarkHouses houses of the split,
// kDefaultBenchmarkEpisodes episodes each, in <cache>/benchmark/<version>-<preset>/ for val (the
// benchmark cow eval runs) and <version>-<preset>-<split>/ for the others (houses/*.json,
// episodes.json.gz), generated on first use. The sh3d-examples preset's are every navigable
// level of Sweet Home 3D's example homes instead, imported (its one split is val), in
// <version>-sh3d-examples-import<kSh3dImportVersion>/. An unknown split is cow::Error.
inline constexpr int32_t kDefaultBenchmarkHouses = 5;
inline constexpr int32_t kDefaultBenchmarkEpisodes = 30;
struct DefaultBenchmark {
  std::filesystem::path episodes;
  std::filesystem::path houses;
};
DefaultBenchmark defaultBenchmark(const Catalog& catalog, const std::string& preset,
                                  const std::string& split = "val");

// The dataset a command runs on, from its --episodes and --houses: the preset's built-in
// episodes of `split` when no episodes file is given; the houses default to the episodes file's
// "houses" folder.
DefaultBenchmark chooseDataset(const Catalog& catalog, const std::string& preset,
                               const std::string& episodes, const std::string& houses,
                               const std::string& split = "val");

// Keeps the episodes whose goal category is one of `keep` (the config's episode_categories;
// empty keeps all), in dataset order. Each kept category must be one of the run's
// `categories` (cow::Error naming episode_categories), and an episode must remain (cow::Error
// naming `file`).
void keepEpisodeCategories(ObjectNavDataset& dataset, const std::vector<std::string>& keep,
                           const std::vector<std::string>& categories,
                           const std::filesystem::path& file);

}  // namespace cow
