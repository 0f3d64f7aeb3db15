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
  // RUN/trajectories/ for the first N episodes (io/trajectory.hpp), unless odometry is the
  // true pose (nothing drifts then).
  int64_t trajectories = 3;
  std::vector<std::string> overrides;  // --set key=value, in order
  std::string furniture_dir = CatalogPaths{}.furniture_dir.string();
  LocalizerConfig clip;  // --clip-weights, --prompts, --precision
};

// The other processes one run's episodes are shared with (dist/: the MPI ranks of `mpirun -np N
// cow eval`). Each prepares the same run; exactly one, the writer, owns the run folder (its
// lock, episodes.jsonl, summary, report) and hands the episodes out, and every one runs them.
class EvaluationPeers {
 public:
  virtual ~EvaluationPeers() = default;
  virtual bool writer() const = 0;
  // Collective, once every process has prepared (the writer has also opened the run folder):
  // `error` is this process's failure, "" when it is ready. Returns "" when all are ready, else
  // the failures, one line each, for the writer to report.
  virtual std::string agree(const std::string& error) = 0;
  // Writer: hands `todo` out from now on (episode ids, in dataset order; `houses`: the house of
  // each, as an index, so that a process can keep to one); each result line another process
  // finishes reaches `deliver`, from another thread, one call at a time.
  virtual void serve(const std::vector<int64_t>& todo, const std::vector<int32_t>& houses,
                     std::function<void(const std::string& line)> deliver) = 0;
  // At most `wanted` episode ids for this process to run next; empty once none are left.
  virtual std::vector<int64_t> take(int32_t wanted) = 0;
  // Not the writer: one finished episode's result line, for the writer.
  virtual void send(const std::string& line) = 0;
  // Asked after every tick: the exit code every process ends with when the run must stop now
  // (a process failed: kUserErrorExitCode; or the writer was interrupted: 128 + signal), else 0.
  virtual int stopping() = 0;
  // This process is done running: it ran dry, stopped, failed (`error`, one line) or was
  // interrupted (`signal`). The writer waits for every other process to end and returns the
  // first failure among them ("" when none); another process returns "".
  virtual std::string finish(const std::string& error, int signal) = 0;
};

struct EvaluationHooks {
  // Runs in the explorer's place (explorer "python": cow.evaluate's policy); nullptr: the
  // explorer the options name.
  Policy* policy = nullptr;
  // Asked after every tick: a signal number stops the run (the episodes in flight dropped, the
  // summary of those done written, "interrupted": true); 0 goes on.
  std::function<int()> interrupted;
  // The processes this run is shared with; nullptr: every episode runs here.
  EvaluationPeers* peers = nullptr;
};

struct EvaluationOutcome {
  Summary summary;
  int signal = 0;  // the signal that stopped the run, 0 when it ran to the end
};

// Runs the evaluation, printing a progress line on stderr and the summary table on stdout.
// Bad options, files or a run folder that cannot be continued: cow::Error naming what is wrong,
// before anything is written. With peers, the writer raises every process's errors and reports
// the interruption of any; the others return an empty outcome, whatever stopped them (the
// writer's exit code is the job's: a launcher that ends the job when one process fails must not
// end it before the writer has said why).
EvaluationOutcome runEvaluation(const EvaluationOptions& options,
                                const EvaluationHooks& hooks = {});

}  // namespace cow
