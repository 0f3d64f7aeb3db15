// cow eval's run, as a library: a navigator on an ObjectNav dataset, batched, writing the run
// folder (episodes.jsonl line by line, flushed at once, summary.json, summary.md, config.json,
// run.json, report.html, videos) with the resume rules of io/run_folder.hpp. The command
// (tools/eval_command.cpp) and the Python module's cow.evaluate both run this, so a Python-side
// policy is measured with exactly cow eval's metrics.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "engine/config.hpp"
#include "io/summary.hpp"
#include "scenes/catalog.hpp"
#include "systems/policy/policy.hpp"

namespace cow {

inline constexpr int64_t kEveryEpisode = -1;  // --limit left out

// Every option of cow eval, with its defaults.
struct EvaluationOptions {
  std::string preset = "habitat-like";
  std::string episodes;  // empty: the default benchmark of the preset
  std::string houses;    // empty: next to the episodes file (its "houses" folder)
  std::string localizer = "oracle";
  std::string explorer = "fbe";
  int32_t batch = 64;
  int32_t threads = 0;
  int32_t max_steps = 500;
  int64_t limit = kEveryEpisode;
  std::string out = "runs/eval";
  bool resume = false;
  bool report = true;     // RUN/report.html at the end
  int64_t video = 0;      // videos of the first N episodes
  std::string video_ids;  // or of these, comma-separated
  std::string video_codec = "h264";
  std::vector<std::string> overrides;  // --set key=value, in order
  std::string furniture_dir = CatalogPaths{}.furniture_dir.string();
  LocalizerConfig clip;  // --clip-weights, --prompts, --precision
};

struct EvaluationHooks {
  // Runs in the explorer's place (explorer "python": cow.evaluate's policy); nullptr: the
  // explorer the options name.
  Policy* policy = nullptr;
  // Asked after every tick: a signal number stops the run (the episodes in flight dropped, the
  // summary of those done written, "interrupted": true); 0 goes on.
  std::function<int()> interrupted;
};

struct EvaluationOutcome {
  Summary summary;
  int signal = 0;  // the signal that stopped the run, 0 when it ran to the end
};

// Runs the evaluation, printing a progress line on stderr and the summary table on stdout.
// Bad options, files or a run folder that cannot be continued: cow::Error naming what is wrong,
// before anything is written.
EvaluationOutcome runEvaluation(const EvaluationOptions& options,
                                const EvaluationHooks& hooks = {});

}  // namespace cow
