// cow profile: the throughput of a navigator at several batch sizes and thread counts (the
// run is io/profile.hpp's): a table on stdout, OUT/profile.jsonl, OUT/trace.json (Perfetto) and
// OUT/profile.html.
#include <memory>

#include "io/profile.hpp"
#include "tools/commands.hpp"
#include "tools/common.hpp"

namespace cow::tools {

void registerProfileCommand(CLI::App& app) {
  struct Options {
    ProfileOptions profile;
    CatalogOptions catalog;
  };
  auto shared = std::make_shared<Options>();
  ProfileOptions* options = &shared->profile;
  EvaluationOptions* run = &options->run;
  CLI::App* cmd = app.add_subcommand(
      "profile", "Measure steps/s, each system's share, memory and house preparation");
  cmd->add_option("--preset", run->preset,
                  "habitat-like, robothor-like, challenge-2021 or "
                  "sh3d-examples")
      ->capture_default_str();
  cmd->add_option("--episodes", run->episodes,
                  "Dataset (habitat-lab ObjectNav json.gz), its episodes cycled; default: the "
                  "preset's built-in benchmark");
  cmd->add_option("--houses", run->houses,
                  "Folder of the houses the episodes name (default: DATASET_DIR/houses)");
  cmd->add_option("--localizer", run->localizer, "oracle, clip-gradcam, clip-patch or clip-lang")
      ->capture_default_str();
  cmd->add_option("--explorer", run->explorer, "fbe, random or learned:FILE")
      ->capture_default_str();
  cmd->add_option("--batch", options->batches, "Batch sizes, comma-separated")
      ->delimiter(',')
      ->capture_default_str();
  cmd->add_option("--threads", options->threads, "Thread counts, comma-separated (0: every core)")
      ->delimiter(',')
      ->capture_default_str();
  cmd->add_option("--seconds", options->seconds, "Measured seconds per configuration")
      ->capture_default_str();
  cmd->add_option("--min-ticks", options->min_ticks,
                  "Measured ticks per configuration, at least (an episode starts with 12 turns)")
      ->capture_default_str();
  cmd->add_option("--trace-ticks", options->trace_ticks,
                  "Ticks of the largest configuration in OUT/trace.json (0: no trace)")
      ->capture_default_str();
  cmd->add_option("--max-steps", run->max_steps, "Steps before an episode ends without STOP")
      ->capture_default_str();
  cmd->add_option("--out", options->out, "Output folder")->capture_default_str();
  cmd->add_option("--set", run->overrides, "Config override key=value (repeatable)");
  addCatalogOptions(*cmd, shared->catalog);
  addClipOptions(*cmd, run->clip);
  cmd->callback([shared] {
    shared->profile.run.furniture_dir = shared->catalog.furniture_dir;
    runProfile(shared->profile);
  });
}

}  // namespace cow::tools
