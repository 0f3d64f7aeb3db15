#include "io/evaluation.hpp"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <set>
#include <string>
#include <string_view>
#include <vector>

#include "engine/error.hpp"
#include "engine/log.hpp"
#include "engine/threads.hpp"
#include "io/episodes.hpp"
#include "io/report.hpp"
#include "io/run_folder.hpp"
#include "io/video.hpp"
#include "run/benchmark.hpp"
#include "run/evaluator.hpp"
#include "run/houses.hpp"
#include "run/localizer_setup.hpp"
#include "run/world.hpp"
#include "scenes/episodes.hpp"
#include "systems/localize/oracle.hpp"
#include "video/mp4_writer.hpp"

namespace cow {
namespace {

namespace fs = std::filesystem;

double seconds(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

void progress(int64_t done, int64_t total, int64_t steps, double elapsed, int64_t successes,
              bool final_line) {
  const double rate = elapsed > 0 ? static_cast<double>(steps) / elapsed : 0.0;
  const double eta =
      done > 0 ? elapsed * static_cast<double>(total - done) / static_cast<double>(done) : 0.0;
  std::fprintf(stderr, "\r[%lld/%lld episodes] %.0f steps/s, success %.1f%%, ETA %.0f s   %s",
               static_cast<long long>(done), static_cast<long long>(total), rate,
               done > 0 ? 100.0 * static_cast<double>(successes) / static_cast<double>(done) : 0.0,
               eta, final_line ? "\n" : "");
  std::fflush(stderr);
}

// A run killed while writing leaves at most its last line unfinished (each line is flushed
// whole); that episode is run again, so the partial line is cut off.
void dropTornLastLine(const fs::path& log_path) {
  const uintmax_t size = fs::file_size(log_path);
  if (size == 0) return;
  std::ifstream in(log_path, std::ios::binary);
  std::string text(static_cast<size_t>(size), '\0');
  in.read(text.data(), static_cast<std::streamsize>(size));
  if (text.back() == '\n') return;
  const size_t keep = text.rfind('\n') == std::string::npos ? 0 : text.rfind('\n') + 1;
  logWarning(log_path.string() + ": dropping an unfinished last line (" +
             std::to_string(size - keep) + " bytes); that episode runs again");
  fs::resize_file(log_path, keep);
}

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

EvaluationOutcome runEvaluation(const EvaluationOptions& options, const EvaluationHooks& hooks) {
  if (options.limit != kEveryEpisode && options.limit < 1)
    throw Error("--limit", "must be at least 1 (leave it out to run every episode)");
  const VideoCodec video_codec = parseVideoCodec(options.video_codec, "--video-codec");
  Config config = presetConfig(options.preset);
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
  const ThreadLimit thread_limit(config.threads);
  // The localizer first: missing CLIP weights fail before anything is written.
  const bool oracle = config.localizer.method == "oracle";
  LoadedLocalizer loaded = loadLocalizer(config.localizer, OracleLocalizer{}.minFraction());
  CatalogPaths catalog_paths;
  catalog_paths.furniture_dir = options.furniture_dir;
  const Catalog catalog = Catalog::open(catalog_paths);
  const DefaultBenchmark dataset_files =
      chooseDataset(catalog, options.preset, options.episodes, options.houses);
  const fs::path& episodes_file = dataset_files.episodes;
  const fs::path& houses_dir = dataset_files.houses;
  ObjectNavDataset dataset = readObjectNavDataset(episodes_file);
  keepEpisodeCategories(dataset, config.episode_categories, config.categories, episodes_file);
  const RunSource source = runSourceOf(episodes_file, houses_dir, dataset);
  if (options.limit != kEveryEpisode &&
      static_cast<int64_t>(dataset.episodes.size()) > options.limit)
    dataset.episodes.resize(static_cast<size_t>(options.limit));
  // No more slots than episodes: results do not depend on the batch, memory does.
  config.batch_size = static_cast<int32_t>(
      std::min<int64_t>(config.batch_size, std::max<size_t>(dataset.episodes.size(), 1)));

  // The explorer before anything is written: a bad network file ends the run here.
  const NavigationSetup setup = navigationSetupFor(config);
  std::unique_ptr<Policy> explorer;
  if (hooks.policy == nullptr) explorer = makeExplorer(setup, config.batch_size);
  Policy& policy = hooks.policy != nullptr ? *hooks.policy : *explorer;
  // A clip-backbone explorer's features: the CLIP localizer's model encodes each frame once
  // more, or with the oracle the model of localizer.weights (loaded before anything is written).
  std::unique_ptr<ClipStack> feature_clip;
  std::unique_ptr<ClipFeatureSystem> clip_features;
  if (policy.readsClipFeatures())
    clip_features =
        std::make_unique<ClipFeatureSystem>(featureModel(loaded, config.localizer, feature_clip));

  const std::set<int64_t> video_ids = videoEpisodes(options, dataset);
  const fs::path run_dir = options.out;
  prepareOutputDir(run_dir, "--out");
  const RunFolderLock lock(run_dir);  // before reading or appending anything
  const fs::path log_path = run_dir / "episodes.jsonl";
  std::vector<EpisodeResult> results;
  if (fs::exists(log_path)) {
    if (!options.resume)
      throw Error(log_path.string(),
                  "already holds results: pass --resume to go on, or another --out");
    checkResumable(run_dir, config, source);
    dropTornLastLine(log_path);
    // Results of episodes past this run's --limit stay in the file, out of this summary.
    for (EpisodeResult& r : readEpisodes(log_path)) {
      if (r.index >= static_cast<int64_t>(dataset.episodes.size())) continue;
      const std::string& id = dataset.episodes[static_cast<size_t>(r.index)].episode_id;
      if (r.episode_id != id)
        throw Error(log_path.string(), "the result of index " + std::to_string(r.index) +
                                           " is episode '" + r.episode_id +
                                           "', the dataset's is '" + id + "'");
      results.push_back(std::move(r));
    }
  }
  recordRun(run_dir, config, source);
  logInfo("cow eval: preset " + config.preset + ", " + std::to_string(dataset.episodes.size()) +
          " episodes from " + episodes_file.string() + ", localizer " + loaded.localizer->name() +
          (oracle ? " (ground-truth masks: the upper bound of localization; no CLIP weights "
                    "are used)"
                  : " (prompts " + config.localizer.prompts + ")") +
          ", explorer " + config.explorer + ", batch " + std::to_string(config.batch_size));

  std::vector<int64_t> done_ids;
  for (const EpisodeResult& r : results) done_ids.push_back(r.index);

  HouseLoader loader = houseLoaderFor(houses_dir, catalog);
  NavigationWorld world(setup, loader, *loaded.localizer, config.categories, &policy,
                        clip_features.get());
  const SuccessDefinition headline = setup.headline;
  VideoConfig video_config;
  video_config.dir = run_dir / "videos";
  video_config.headline = headline;
  video_config.encoding.codec = video_codec;
  EpisodeVideoRecorder videos(video_config, video_ids, world.capacity());

  EpisodeLog log(log_path);
  int64_t successes = 0;
  EvaluatorObserver observer;
  observer.started = [&](int32_t slot) { videos.begin(world, slot); };
  observer.ticked = [&] { videos.record(world); };
  observer.finished = [&](int32_t slot, const EpisodeResult& result) {
    videos.finish(slot, result);
    log.write(result);
    results.push_back(result);
    successes += headline == SuccessDefinition::kCow ? result.success_cow : result.success_habitat;
  };
  Evaluator evaluator(world, datasetEpisodes(dataset), done_ids, observer);
  const auto t0 = std::chrono::steady_clock::now();
  double last_report = -1;
  const bool tty = ::isatty(STDERR_FILENO) != 0;
  // Ctrl-C or a TERM stops filling slots: the episodes in flight are dropped (a resumed run
  // reruns them) and the summary of those done is written.
  const auto interrupted = [&hooks] { return hooks.interrupted ? hooks.interrupted() : 0; };
  int signal = 0;
  while (!evaluator.done() && (signal = interrupted()) == 0) {
    evaluator.tick();
    const double elapsed = seconds(t0);
    if (elapsed - last_report >= (tty ? 0.5 : 10.0)) {
      progress(evaluator.finished(), evaluator.total(), evaluator.steps(), elapsed, successes,
               !tty);
      last_report = elapsed;
    }
  }
  progress(evaluator.finished(), evaluator.total(), evaluator.steps(), seconds(t0), successes,
           true);
  logInfo("houses in memory at the end: " + std::to_string(world.loadedHouses()) + " (" +
          std::to_string(world.loadedHouseBytes() >> 20) + " MB of geometry and textures)");
  logInfo(formatTimings(world.timings()));

  Summary summary = summarize(results, headline, config.categories);
  if (signal != 0) {
    summary.interrupted = true;
    summary.planned = static_cast<int64_t>(dataset.episodes.size());
  }
  writeSummary(summary, run_dir);
  if (options.report) writeRunReport({run_dir}, run_dir / "report.html");
  std::printf("%s", summaryMarkdown(summary).c_str());
  std::printf("\nresults in %s (episodes.jsonl, summary.json, summary.md, config.json%s)\n",
              run_dir.string().c_str(), options.report ? ", report.html" : "");
  if (signal != 0) {
    logWarning(std::string("interrupted by ") + (signal == SIGINT ? "SIGINT" : "SIGTERM") +
               " after " + std::to_string(results.size()) + " of " +
               std::to_string(dataset.episodes.size()) +
               " episodes (those in flight dropped): --resume goes on");
  }
  return {summary, signal};
}

}  // namespace cow
