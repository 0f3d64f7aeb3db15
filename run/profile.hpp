// Throughput of the batched loop, measured the one way cow profile and bench/ both use: an
// Evaluator ticked for a time, with steps/s, each step's share of the tick and items/s, the
// table's memory per slot, and the time spent preparing houses, all from the same run.
#pragma once

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json_fwd.hpp>

#include "engine/pipeline.hpp"
#include "engine/trace.hpp"
#include "run/evaluator.hpp"
#include "run/world.hpp"

namespace cow {

struct ThroughputOptions {
  double seconds = 3;        // measure at least this long...
  int64_t min_ticks = 10;    // ...and this many ticks (unless the episodes run out)
  int64_t warmup_ticks = 0;  // ticks before the measurement: only their house loads are counted
  // When given, the first `trace_ticks` ticks (warm-up first) are recorded into it.
  TraceRecorder* trace = nullptr;
  int64_t trace_ticks = 0;
};

struct ThroughputSample {
  int32_t batch = 0;
  int32_t threads = 0;
  int64_t ticks = 0;
  int64_t steps = 0;     // actions executed
  int64_t episodes = 0;  // finished during the measurement
  double seconds = 0;    // wall time of the measured ticks
  std::vector<StepTiming> timings;
  int64_t bytes_per_slot = 0;  // the agent table's
  // Each column's bytes per slot, largest first (ties by name).
  std::vector<std::pair<std::string, int64_t>> column_bytes;
  int64_t resident_bytes = 0;  // the process's, at the end
  // Houses that started being used during the measured ticks, the time preparing them took
  // (ahead, on a background thread, or when needed), and the time the slots waited for them.
  int64_t houses_prepared = 0;
  double house_prepare_s = 0;
  double house_wait_s = 0;
  int64_t warmup_houses_prepared = 0;  // the same during the warm-up ticks
  double warmup_house_prepare_s = 0;
  int32_t loaded_houses = 0;
  int64_t loaded_house_bytes = 0;

  double stepsPerSecond() const { return seconds > 0 ? static_cast<double>(steps) / seconds : 0; }
  // Preparing one house, over the warm-up and the measurement (0 when none was prepared).
  double msPerHouse() const;
  // Wall time outside every step (starting and finishing episodes, house loads, observers).
  double outsideStepsSeconds() const;
};

// Ticks `evaluator` (over `world`) as `options` say; `threads` is recorded as given.
ThroughputSample measureThroughput(NavigationWorld& world, Evaluator& evaluator, int32_t threads,
                                   const ThroughputOptions& options);

// `count` episodes cycling through `episodes` (a dataset's, in order; at least one): the k-th
// time round, an episode's id is its own plus k times their number, so that every start draws
// fresh random streams. A dataset stream over them runs as cow eval does (houses prepared
// ahead), for as long as a measurement needs.
std::vector<EpisodeToRun> cycledEpisodes(const std::vector<EpisodeToRun>& episodes, int64_t count);

// One JSON object per sample: batch, threads, ticks, steps, episodes, seconds, steps_per_s,
// bytes_per_slot, columns (name, bytes_per_slot; largest first), resident_bytes,
// houses_prepared, house_prepare_s, house_wait_s, house_wait_share (of the measured wall time),
// warmup_houses_prepared, warmup_house_prepare_s, ms_per_house, loaded_houses,
// loaded_house_bytes, outside_steps_share, systems (per step: name, calls, total_ms,
// ms_per_call, items, items_per_s, share of the measured wall time).
nlohmann::json throughputToJson(const ThroughputSample& sample);

// A fixed-width table, one row per sample: threads, batch, steps/s, per-slot memory, house
// preparation, then each step's share of the wall time.
std::string formatThroughputTable(const std::vector<ThroughputSample>& samples);

// The process's resident memory now (from /proc/self/statm), 0 where that cannot be read.
int64_t residentBytes();

}  // namespace cow
