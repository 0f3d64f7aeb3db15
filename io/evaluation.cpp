#include "io/evaluation.hpp"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <deque>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <set>
#include <string>
#include <string_view>
#include <vector>

#include "engine/error.hpp"
#include "engine/log.hpp"
#include "engine/threads.hpp"
#include "io/episodes.hpp"
#include "io/prepared_run.hpp"
#include "io/report.hpp"
#include "io/run_folder.hpp"
#include "io/trajectory.hpp"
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

// The writer's hold on the run folder: its lock, and the results an earlier run left
// (--resume), checked against this run's dataset.
struct OpenRunFolder {
  std::unique_ptr<RunFolderLock> lock;
  std::vector<EpisodeResult> results;
};

OpenRunFolder openRunFolder(const EvaluationOptions& options, const PreparedRun& run) {
  OpenRunFolder folder;
  const fs::path run_dir = options.out;
  prepareOutputDir(run_dir, "--out");
  folder.lock = std::make_unique<RunFolderLock>(run_dir);  // before reading or appending anything
  const fs::path log_path = run_dir / "episodes.jsonl";
  if (fs::exists(log_path)) {
    if (!options.resume)
      throw Error(log_path.string(),
                  "already holds results: pass --resume to go on, or another --out");
    checkResumable(run_dir, run.config, run.source);
    dropTornLastLine(log_path);
    // Results of episodes past this run's --limit stay in the file, out of this summary.
    for (EpisodeResult& r : readEpisodes(log_path)) {
      if (r.index >= static_cast<int64_t>(run.dataset.episodes.size())) continue;
      const std::string& id = run.dataset.episodes[static_cast<size_t>(r.index)].episode_id;
      if (r.episode_id != id)
        throw Error(log_path.string(), "the result of index " + std::to_string(r.index) +
                                           " is episode '" + r.episode_id +
                                           "', the dataset's is '" + id + "'");
      folder.results.push_back(std::move(r));
    }
  }
  recordRun(run_dir, run.config, run.source);
  return folder;
}

// The failures of several processes, one a line: all but the last printed as the command prints
// an error, the last raised.
[[noreturn]] void raiseFailures(const std::string& failures) {
  std::string_view rest = failures;
  for (size_t end; (end = rest.find('\n')) != std::string_view::npos; rest.remove_prefix(end + 1))
    std::fprintf(stderr, "cow: %.*s\n", static_cast<int>(end), rest.data());
  throw Error("", std::string(rest));
}

}  // namespace

EvaluationOutcome runEvaluation(const EvaluationOptions& options, const EvaluationHooks& hooks) {
  EvaluationPeers* const peers = hooks.peers;
  const bool writer = peers == nullptr || peers->writer();
  std::unique_ptr<PreparedRun> prepared;
  OpenRunFolder folder;
  if (peers == nullptr) {
    prepared = prepareRun(options, hooks);
    folder = openRunFolder(options, *prepared);
  } else {
    // Every process prepares; a failure anywhere ends them all, reported by the writer.
    std::string error;
    try {
      prepared = prepareRun(options, hooks);
      if (writer) folder = openRunFolder(options, *prepared);
    } catch (const Error& e) {
      error = e.what();
    }
    const std::string failures = peers->agree(error);
    if (!failures.empty()) {
      if (writer) raiseFailures(failures);
      return {};
    }
  }
  PreparedRun& run = *prepared;
  const Config& config = run.config;
  const ObjectNavDataset& dataset = run.dataset;
  const fs::path run_dir = options.out;
  std::vector<EpisodeResult>& results = folder.results;
  const bool oracle = config.localizer.method == "oracle";
  if (writer)
    logInfo("cow eval: preset " + config.preset + ", " + std::to_string(dataset.episodes.size()) +
            " episodes from " + run.episodes_file.string() + ", localizer " +
            run.loaded.localizer->name() +
            (oracle ? " (ground-truth masks: the upper bound of localization; no CLIP weights "
                      "are used)"
                    : " (prompts " + config.localizer.prompts + ")") +
            ", explorer " + config.explorer + ", batch " + std::to_string(config.batch_size));

  std::vector<int64_t> done_ids;
  for (const EpisodeResult& r : results) done_ids.push_back(r.index);

  HouseLoader loader = houseLoaderFor(run.houses_dir, *run.catalog);
  NavigationWorld world(run.setup, loader, *run.loaded.localizer, config.categories, run.policy,
                        run.clip_features.get());
  const SuccessDefinition headline = run.setup.headline;
  VideoConfig video_config;
  video_config.dir = run_dir / "videos";
  video_config.headline = headline;
  video_config.encoding.codec = run.video_codec;
  EpisodeVideoRecorder videos(video_config, run.video_ids, world.capacity());
  TrajectoryRecorder trajectories(run_dir / "trajectories", run.trajectory_ids, world.capacity());

  // The writer's results: its own episodes' and, with peers, those the others send (from the
  // thread that receives them).
  std::unique_ptr<EpisodeLog> log;
  if (writer) log = std::make_unique<EpisodeLog>(run_dir / "episodes.jsonl");
  std::mutex results_mutex;
  int64_t successes = 0, finished_steps = 0, finished_here = 0;
  const auto record = [&](const EpisodeResult& result) {
    const std::lock_guard<std::mutex> hold(results_mutex);
    log->write(result);
    results.push_back(result);
    successes += headline == SuccessDefinition::kCow ? result.success_cow : result.success_habitat;
    finished_steps += result.steps;
    ++finished_here;
  };
  EvaluatorObserver observer;
  observer.started = [&](int32_t slot) {
    if (videos.begin(world, slot)) world.observeRgb(slot);
    trajectories.begin(world, slot);
  };
  observer.ticked = [&] {
    videos.record(world);
    trajectories.record(world);
  };
  observer.finished = [&](int32_t slot, const EpisodeResult& result) {
    videos.finish(slot, result);
    trajectories.finish(world, slot, result);
    if (writer)
      record(result);
    else
      peers->send(toJsonLine(result));
  };
  const std::vector<EpisodeToRun> episodes = datasetEpisodes(dataset);
  int64_t planned = 0;  // episodes this run starts (the writer's count, over every process)
  std::unique_ptr<Evaluator> evaluator;
  std::deque<int64_t> handed;  // ids the peers gave this process, not yet started
  if (peers == nullptr) {
    evaluator = std::make_unique<Evaluator>(world, episodes, done_ids, observer);
    planned = evaluator->total();
  } else {
    if (writer) {
      const std::set<int64_t> done(done_ids.begin(), done_ids.end());
      std::vector<int64_t> todo;
      std::vector<int32_t> houses;
      std::map<std::string_view, int32_t> house_index;
      for (const EpisodeToRun& e : episodes) {
        if (done.count(e.id) != 0) continue;
        todo.push_back(e.id);
        houses.push_back(
            house_index.emplace(e.episode->scene_id, static_cast<int32_t>(house_index.size()))
                .first->second);
      }
      planned = static_cast<int64_t>(todo.size());
      peers->serve(todo, houses, [&](const std::string& line) {
        record(parseJsonLine(line, "a result line from another process"));
      });
    }
    // Once rank 0 has none left it never has any again: no more asking.
    bool handed_out = false;
    const auto refill = [&] {
      if (!handed.empty() || handed_out) return;
      for (int64_t id : peers->take(config.batch_size)) handed.push_back(id);
      handed_out = handed.empty();
    };
    EpisodeFeed feed;
    feed.next = [&](int32_t) -> std::optional<EpisodeToRun> {
      refill();
      if (handed.empty()) return std::nullopt;
      const int64_t id = handed.front();
      handed.pop_front();
      COW_ASSERT(id >= 0 && id < static_cast<int64_t>(episodes.size()));
      return episodes[static_cast<size_t>(id)];
    };
    // When every id held has started, the next chunk is taken now rather than when a slot
    // frees: rank 0 keeps a rank on one house while it can, so a new house comes with a new
    // chunk, and this way it is prepared while the last episodes of the current one run.
    feed.upcoming_scenes = [&] {
      refill();
      std::vector<std::string> scenes;
      for (const int64_t id : handed)
        scenes.push_back(episodes[static_cast<size_t>(id)].episode->scene_id);
      return scenes;
    };
    evaluator = std::make_unique<Evaluator>(world, std::move(feed), observer);
  }
  const auto t0 = std::chrono::steady_clock::now();
  double last_report = -1;
  const bool tty = ::isatty(STDERR_FILENO) != 0;
  const auto report = [&](bool final_line) {
    const std::lock_guard<std::mutex> hold(results_mutex);
    // Alone, the steps of the episodes in flight count too; with peers only finished ones do.
    progress(finished_here, planned, peers == nullptr ? evaluator->steps() : finished_steps,
             seconds(t0), successes, final_line);
  };
  // Ctrl-C or a TERM stops filling slots: the episodes in flight are dropped (a resumed run
  // reruns them) and the summary of those done is written.
  const auto interrupted = [&hooks] { return hooks.interrupted ? hooks.interrupted() : 0; };
  int signal = 0;
  std::string failure;
  try {
    while (!evaluator->done() && (signal = interrupted()) == 0 &&
           (peers == nullptr || peers->stopping() == 0)) {
      evaluator->tick();
      const double elapsed = seconds(t0);
      if (writer && elapsed - last_report >= (tty ? 0.5 : 10.0)) {
        report(!tty);
        last_report = elapsed;
      }
    }
  } catch (const Error& e) {
    if (peers == nullptr) throw;
    failure = e.what();  // the others stop too; the writer reports it
  }
  if (peers != nullptr) {
    const std::string failed = peers->finish(failure, signal);
    if (!writer) return {};
    if (!failure.empty()) throw Error("", failure);
    if (!failed.empty()) raiseFailures(failed);
    // A rank interrupted on its own, perhaps after this one ran dry: the run is incomplete.
    const int stop_code = peers->stopping();
    if (signal == 0 && stop_code > 128) signal = stop_code - 128;
  }
  report(true);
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
