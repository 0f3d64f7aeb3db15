// cow profile's run, as a library: the throughput of one navigator (preset, localizer, explorer,
// dataset as cow eval takes them) at each batch size and thread count, measured with
// run/profile.hpp. It writes OUT/profile.jsonl (one line per configuration), OUT/trace.json (a
// Chrome Trace Event file of the first ticks of the largest configuration: one span per system
// per thread, house loads on their own track; opens in ui.perfetto.dev) and OUT/profile.html
// (io/profile_report.hpp), and prints the table.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "io/evaluation.hpp"
#include "run/profile.hpp"

namespace cow {

struct ProfileOptions {
  // The navigator and dataset (preset, episodes, houses, localizer, explorer, max_steps, limit,
  // overrides, catalogue, CLIP); its batch, threads, out and output options are not used.
  EvaluationOptions run;
  std::vector<int32_t> batches = {16, 64, 256};
  std::vector<int32_t> threads = {1, 2};  // 0: every core
  double seconds = 3;                     // measured per configuration, and at least...
  // ...this many ticks: an episode starts with a turn on the spot (12 ticks), so a short
  // measurement at a large batch would see nothing else.
  int64_t min_ticks = 30;
  int64_t trace_ticks = 4;  // ticks on the trace; 0: no trace.json
  std::string out = "runs/profile";
};

// Each configuration's sample, threads outermost, in the order given. Bad options or input
// raise cow::Error naming the option or file, before anything is written.
std::vector<ThroughputSample> runProfile(const ProfileOptions& options);

}  // namespace cow
