// cow eval: run a navigator on an ObjectNav dataset, batched, and report the field's metrics
// (the run itself is io/evaluation.hpp's, which cow.evaluate runs too). Each finished episode's
// line is appended to RUN/episodes.jsonl and flushed at once, so a killed run loses only the
// episodes in flight and --resume goes on from there.
#include <cstdlib>
#include <memory>

#include "engine/error.hpp"
#include "io/evaluation.hpp"
#include "io/sweep.hpp"
#include "tools/commands.hpp"
#include "tools/common.hpp"
#ifdef COW_HAVE_MPI
#include "dist/mpi_peers.hpp"
#endif

namespace cow::tools {
namespace {

struct EvalOptions {
  EvaluationOptions run;
  std::vector<std::string> sweeps;  // --sweep KEY=V1,V2,...
  CatalogOptions catalog;
};

// Whether an MPI launcher started this process as one of several ranks, by what it puts in the
// environment: mpirun (OpenMPI's variables), srun with PMIx or PMI-2. A plain `cow eval` never
// initializes MPI.
bool startedAsRanks() {
  const auto number = [](const char* name) {
    const char* value = std::getenv(name);
    return value == nullptr ? 0 : std::atoi(value);
  };
  return number("OMPI_COMM_WORLD_SIZE") > 1 || number("PMI_SIZE") > 1 ||
         (std::getenv("PMIX_RANK") != nullptr && number("SLURM_STEP_NUM_TASKS") != 1);
}

void run(EvalOptions& options) {
  options.run.furniture_dir = options.catalog.furniture_dir;
  // Ctrl-C or a TERM stops filling slots: the episodes in flight are dropped (a resumed run
  // reruns them) and the summary of those done is written.
  const InterruptGuard interrupt;
  EvaluationHooks hooks;
  hooks.interrupted = [&interrupt] { return interrupt.signal(); };
  if (!options.sweeps.empty()) {
    if (startedAsRanks())
      throw Error("--sweep", "runs in one process: under mpirun, run one cow eval per combination");
    const int signal = runSweep(options.run, parseSweepAxes(options.sweeps), hooks);
    if (signal != 0) throw Interrupted{signal};
    return;
  }
  EvaluationOutcome outcome;
  if (startedAsRanks()) {
#ifdef COW_HAVE_MPI
    // One batched evaluator per rank; rank 0 hands the episodes out and writes the run folder.
    const dist::MpiSession session;
    dist::MpiPeers peers(session);
    if (session.size() > 1) hooks.peers = &peers;
    outcome = runEvaluation(options.run, hooks);
#else
    throw Error("mpirun",
                "this cow was built without MPI (no OpenMPI found at build time): "
                "rebuild with libopenmpi-dev installed, or run cow eval alone");
#endif
  } else {
    outcome = runEvaluation(options.run, hooks);
  }
  if (outcome.signal != 0) throw Interrupted{outcome.signal};
}

}  // namespace

void registerEvalCommand(CLI::App& app) {
  auto shared = std::make_shared<EvalOptions>();
  EvaluationOptions* options = &shared->run;
  CLI::App* cmd = app.add_subcommand("eval", "Evaluate a navigator on ObjectNav episodes");
  cmd->add_option("--preset", options->preset,
                  "habitat-like, robothor-like, challenge-2021 or sh3d-examples")
      ->capture_default_str();
  cmd->add_option(
      "--episodes", options->episodes,
      "Dataset (habitat-lab ObjectNav json.gz); default: the preset's built-in benchmark");
  cmd->add_option(
      "--houses", options->houses,
      "Folder of the house specs the episodes' scene ids name (default: DATASET_DIR/houses)");
  cmd->add_option("--localizer", options->localizer,
                  "oracle (ground truth), clip-gradcam, clip-patch or clip-lang")
      ->capture_default_str();
  cmd->add_option("--explorer", options->explorer,
                  "fbe, random (random moves until the localizer fires, then the same "
                  "exploit) or learned:FILE (the network cow.learn.export wrote to FILE, then "
                  "the same exploit; a navigator network, which stops, drives the whole "
                  "episode); python is cow.evaluate's (a Python policy function)")
      ->capture_default_str();
  cmd->add_option("--batch", options->batch, "Episodes stepped together")->capture_default_str();
  cmd->add_option("--threads", options->threads, "Worker threads (0: all cores)")
      ->capture_default_str();
  cmd->add_option("--max-steps", options->max_steps, "Steps before an episode ends without STOP")
      ->capture_default_str();
  cmd->add_option("--limit", options->limit, "Run only the first N episodes");
  cmd->add_option("--out", options->out, "Run directory")->capture_default_str();
  cmd->add_flag("--resume", options->resume, "Skip the episodes already in RUN/episodes.jsonl");
  cmd->add_flag("!--no-report", options->report, "Do not write RUN/report.html at the end");
  cmd->add_option("--video", options->video,
                  "Write RUN/videos/episode_<index>.mp4 for the first N episodes");
  cmd->add_option("--video-ids", options->video_ids,
                  "Write videos of these episodes (the dataset's episode_id, comma-separated)");
  cmd->add_option("--video-codec", options->video_codec,
                  "h264 (plays in browsers) or mpeg4 (faster to encode)")
      ->capture_default_str();
  cmd->add_option("--sweep", shared->sweeps,
                  "KEY=V1,V2,...: a run per value (several --sweep: per combination) in "
                  "OUT/KEY=VALUE,.../, compared in OUT/report.html and OUT/sweep.md");
  cmd->add_option("--trajectories", options->trajectories,
                  "Write RUN/trajectories/ (true, estimated and dead-reckoned paths; with "
                  "odometry=slam the map with and without correction) for the first N episodes")
      ->capture_default_str();
  cmd->add_option("--set", options->overrides, "Config override key=value (repeatable)");
  addCatalogOptions(*cmd, shared->catalog);
  addClipOptions(*cmd, options->clip);
  cmd->callback([shared] { run(*shared); });
}

}  // namespace cow::tools
