#include "io/prepared_run.hpp"

#include <algorithm>
#include <map>
#include <string>
#include <string_view>

#include "engine/error.hpp"
#include "run/benchmark.hpp"
#include "systems/localize/oracle.hpp"

namespace cow {
namespace {

// The episodes (by index) --video / --video-ids select; --video-ids names the dataset's own
// episode ids, and one the dataset (or this run's --limit) does not hold is an error.
std::set<int64_t> videoEpisodes(const EvaluationOptions& options, const ObjectNavDataset& dataset) {
  const int64_t episodes = static_cast<int64_t>(dataset.episodes.size());
  std::set<int64_t> indices;
  if (options.video < 0) throw Error("--video", "must be at least 0");
  for (int64_t i = 0; i < std::min(options.video, episodes); ++i) indices.insert(i);
  std::map<std::string_view, int64_t> index_of;
  for (int64_t i = 0; i < episodes; ++i)
    index_of.emplace(dataset.episodes[static_cast<size_t>(i)].episode_id, i);
  std::string_view rest = options.video_ids;
  while (!rest.empty()) {
    const size_t comma = std::min(rest.find(','), rest.size());
    const std::string item(rest.substr(0, comma));
    rest.remove_prefix(std::min(comma + 1, rest.size()));
    const auto found = index_of.find(item);
    if (found == index_of.end())
      throw Error("--video-ids", "no episode '" + item + "' among the run's " +
                                     std::to_string(episodes) + " episodes");
    indices.insert(found->second);
  }
  return indices;
}

}  // namespace

std::unique_ptr<PreparedRun> prepareRun(const EvaluationOptions& options,
                                        const EvaluationHooks& hooks) {
  auto run = std::make_unique<PreparedRun>();
  if (options.limit != kEveryEpisode && options.limit < 1)
    throw Error("--limit", "must be at least 1 (leave it out to run every episode)");
  run->video_codec = parseVideoCodec(options.video_codec, "--video-codec");
  Config& config = run->config;
  config = presetConfig(options.preset);
  setConfigValue(config, "batch_size", std::to_string(options.batch), "--batch");
  setConfigValue(config, "threads", std::to_string(options.threads), "--threads");
  setConfigValue(config, "max_steps", std::to_string(options.max_steps), "--max-steps");
  applyOverride(config, "explorer=" + options.explorer);
  chooseLocalizer(options.localizer, options.clip, config.localizer);
  for (const std::string& assignment : options.overrides) applyOverride(config, assignment);
  if ((hooks.policy != nullptr) != (config.explorer == "python"))
    throw Error("--explorer",
                hooks.policy != nullptr
                    ? "a policy function runs as explorer python, not " + config.explorer
                    : "python is the explorer of cow.evaluate (a Python policy "
                      "function); cow eval runs fbe, random or learned:FILE");
  run->thread_limit = std::make_unique<ThreadLimit>(config.threads);
  // The localizer first: missing CLIP weights fail before anything is written.
  run->loaded = loadLocalizer(config.localizer, OracleLocalizer{}.minFraction());
  CatalogPaths catalog_paths;
  catalog_paths.furniture_dir = options.furniture_dir;
  run->catalog = std::make_unique<Catalog>(Catalog::open(catalog_paths));
  const DefaultBenchmark dataset_files =
      chooseDataset(*run->catalog, options.preset, options.episodes, options.houses);
  run->episodes_file = dataset_files.episodes;
  run->houses_dir = dataset_files.houses;
  ObjectNavDataset& dataset = run->dataset;
  dataset = readObjectNavDataset(run->episodes_file);
  keepEpisodeCategories(dataset, config.episode_categories, config.categories, run->episodes_file);
  run->source = runSourceOf(run->episodes_file, run->houses_dir, dataset);
  if (options.limit != kEveryEpisode &&
      static_cast<int64_t>(dataset.episodes.size()) > options.limit)
    dataset.episodes.resize(static_cast<size_t>(options.limit));
  // No more slots than episodes: results do not depend on the batch, memory does.
  config.batch_size = static_cast<int32_t>(
      std::min<int64_t>(config.batch_size, std::max<size_t>(dataset.episodes.size(), 1)));

  // The explorer before anything is written: a bad network file ends the run here.
  run->setup = navigationSetupFor(config);
  if (hooks.policy == nullptr) run->explorer = makeExplorer(run->setup, config.batch_size);
  run->policy = hooks.policy != nullptr ? hooks.policy : run->explorer.get();
  // A clip-backbone explorer's features: the CLIP localizer's model encodes each frame once
  // more, or with the oracle the model of localizer.weights (loaded before anything is written).
  if (run->policy->readsClipFeatures())
    run->clip_features = std::make_unique<ClipFeatureSystem>(
        featureModel(run->loaded, config.localizer, run->feature_clip));
  run->video_ids = videoEpisodes(options, dataset);
  // Videos are the only reader outside the tick, of the slots they film.
  run->setup.rgb_readers = run->video_ids.empty() ? RgbReaders::kNone : RgbReaders::kMarkedSlots;
  if (options.trajectories < 0) throw Error("--trajectories", "must be at least 0");
  if (config.odometry != OdometryMode::kTruePose)
    for (int64_t i = 0;
         i < std::min<int64_t>(options.trajectories, static_cast<int64_t>(dataset.episodes.size()));
         ++i)
      run->trajectory_ids.insert(i);
  return run;
}

}  // namespace cow
