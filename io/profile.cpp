#include "io/profile.hpp"

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>

#include <nlohmann/json.hpp>

#include "engine/error.hpp"
#include "engine/log.hpp"
#include "engine/threads.hpp"
#include "engine/trace.hpp"
#include "io/prepared_run.hpp"
#include "io/profile_report.hpp"
#include "io/run_folder.hpp"
#include "io/summary.hpp"
#include "run/evaluator.hpp"
#include "run/houses.hpp"
#include "run/world.hpp"

namespace cow {
namespace {

namespace fs = std::filesystem;

void checkOptions(const ProfileOptions& options) {
  if (options.batches.empty()) throw Error("--batch", "needs at least one batch size");
  for (int32_t b : options.batches)
    if (b < 1) throw Error("--batch", "batch sizes are at least 1, got " + std::to_string(b));
  if (options.threads.empty()) throw Error("--threads", "needs at least one thread count");
  for (int32_t t : options.threads)
    if (t < 0)
      throw Error("--threads", "thread counts are 0 (all cores) or more, got " + std::to_string(t));
  if (!(options.seconds > 0)) throw Error("--seconds", "must be more than 0");
  if (options.min_ticks < 1) throw Error("--min-ticks", "must be at least 1");
  if (options.trace_ticks < 0) throw Error("--trace-ticks", "must be at least 0");
}

// The processor, from /proc/cpuinfo ("" where it does not say).
std::string processorName() {
  std::ifstream cpuinfo("/proc/cpuinfo");
  for (std::string line; std::getline(cpuinfo, line);) {
    if (!line.starts_with("model name")) continue;
    const size_t colon = line.find(':');
    if (colon != std::string::npos) return line.substr(line.find_first_not_of(' ', colon + 1));
  }
  return "";
}

}  // namespace

std::vector<ThroughputSample> runProfile(const ProfileOptions& options) {
  checkOptions(options);
  EvaluationOptions run_options = options.run;
  run_options.threads = 0;  // each configuration sets its own limit
  run_options.batch = 1;
  run_options.trajectories = 0;
  const std::unique_ptr<PreparedRun> prepared = prepareRun(run_options);
  const PreparedRun& run = *prepared;
  const fs::path out = options.out;
  prepareOutputDir(out, "--out");
  const fs::path lines_path = out / "profile.jsonl";
  std::ofstream lines(lines_path, std::ios::binary | std::ios::trunc);
  if (!lines) throw Error(lines_path.string(), "cannot be written");

  const std::vector<EpisodeToRun> episodes = datasetEpisodes(run.dataset);
  const HouseLoader loader = houseLoaderFor(run.houses_dir, *run.catalog);
  // The trace is of the last configuration with the most threads and the largest batch.
  const auto resolved = [](int32_t threads) { return threads == 0 ? hardwareThreads() : threads; };
  int32_t trace_threads = 0;
  for (int32_t t : options.threads) trace_threads = std::max(trace_threads, resolved(t));
  const int32_t trace_batch = *std::max_element(options.batches.begin(), options.batches.end());
  std::unique_ptr<TraceRecorder> trace;  // the traced configuration's
  const nlohmann::json about = {
      {"preset", run.config.preset},     {"localizer", run.loaded.localizer->name()},
      {"explorer", run.config.explorer}, {"episodes_file", run.episodes_file.string()},
      {"processor", processorName()},    {"hardware_threads", hardwareThreads()}};
  logInfo("cow profile: preset " + run.config.preset + ", localizer " +
          run.loaded.localizer->name() + ", explorer " + run.config.explorer + ", " +
          std::to_string(episodes.size()) + " episodes cycled from " + run.episodes_file.string() +
          ", " + formatFixed(options.seconds, 1) + " s per configuration");
  std::vector<ThroughputSample> samples;
  for (int32_t threads : options.threads) {
    const ThreadLimit limit(threads);
    for (int32_t batch : options.batches) {
      Config config = run.config;
      config.batch_size = batch;
      config.threads = limit.threads();
      NavigationSetup setup = navigationSetupFor(config);
      setup.rgb_readers = RgbReaders::kNone;  // as cow eval without videos
      const std::unique_ptr<Policy> explorer = makeExplorer(setup, batch);
      NavigationWorld world(setup, loader, *run.loaded.localizer, config.categories, explorer.get(),
                            run.clip_features.get());
      // Enough episodes that the stream does not run dry within a measurement: 200 a slot, where
      // an episode takes tens to hundreds of ticks (the measurement ends early if it does).
      const int64_t enough =
          std::max<int64_t>(20 * static_cast<int64_t>(episodes.size()), int64_t{200} * batch);
      Evaluator evaluator(world, cycledEpisodes(episodes, enough));
      ThroughputOptions measure;
      measure.seconds = options.seconds;
      measure.min_ticks = options.min_ticks;
      measure.warmup_ticks = 1;  // the first houses load, the thread pool wakes up
      const bool traced = limit.threads() == trace_threads && batch == trace_batch;
      if (traced && options.trace_ticks > 0) {
        trace = std::make_unique<TraceRecorder>();
        measure.trace = trace.get();
        measure.trace_ticks = options.trace_ticks;
      }
      samples.push_back(measureThroughput(world, evaluator, limit.threads(), measure));
      nlohmann::json line = throughputToJson(samples.back());
      line.update(about);
      lines << line.dump() << '\n';
      lines.flush();
      if (!lines) throw Error(lines_path.string(), "cannot be written");
      std::fprintf(stderr, "  threads %d, batch %d: %.1f steps/s\n", limit.threads(), batch,
                   samples.back().stepsPerSecond());
    }
  }
  std::printf("%s", formatThroughputTable(samples).c_str());
  std::string written = "profile.jsonl, profile.html";
  if (trace != nullptr) {
    trace->writeChromeTrace(out / "trace.json", "cow profile " + run.config.preset);
    written += ", trace.json (open it in ui.perfetto.dev)";
  }
  writeProfileReport(lines_path, out / "profile.html");
  std::printf("\nprofile in %s (%s)\n", out.string().c_str(), written.c_str());
  return samples;
}

}  // namespace cow
