// The tick as an ordered list of steps, each a free function over the table, declared in one
// place (systems/pipeline.cpp) so that the tick reads like a table of contents. run() executes
// the steps in order and times each one, for `cow profile`'s per-system breakdown.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json_fwd.hpp>

#include "engine/table.hpp"

namespace cow {

// What a step sees: the table, the step's to read and write. Settings and shared data (scenes,
// models) are the pipeline owner's, captured by the step when the pipeline is declared, and
// read-only during a tick.
struct StepContext {
  Table& table;
  int64_t tick = 0;  // index of the tick being run, 0 first
};

// A step returns how many items it processed (rays, slots, pixels...), for items/s; 0 is fine.
using StepFunction = std::function<int64_t(const StepContext&)>;

struct Step {
  std::string name;         // "render"
  std::string description;  // one line: "reads true_pose, writes rgb, depth, instance"
  StepFunction run;
};

// Totals of one step over every run() since the last resetTimings().
struct StepTiming {
  std::string name;
  std::string description;
  int64_t calls = 0;
  int64_t total_ns = 0;  // wall time, steady_clock
  int64_t items = 0;
};

class Pipeline {
 public:
  Pipeline() = default;
  explicit Pipeline(std::vector<Step> steps);

  // Appends a step; names are unique (a repeat is a programmer error).
  Pipeline& add(std::string name, std::string description, StepFunction run);

  // One tick: every step in order, each timed. Allocation-free unless a trace is recording.
  void run(const StepContext& context);

  const std::vector<Step>& steps() const { return steps_; }
  std::vector<StepTiming> timings() const;  // in step order
  int64_t ticks() const { return ticks_; }
  void resetTimings();

 private:
  struct Totals {
    int64_t calls = 0, total_ns = 0, items = 0;
  };
  std::vector<Step> steps_;
  std::vector<Totals> totals_;
  int64_t ticks_ = 0;
};

// A fixed-width table, one row per step and a total row:
// step, calls, total ms, ms/call, items/s, share of the tick.
std::string formatTimings(const std::vector<StepTiming>& timings);
// The same as JSON, for bench/ output: [{"name", "calls", "total_ms", "ms_per_call",
// "items", "items_per_s", "share"}, ...]; the share is of `share_of_ns` when given (a run's wall
// time), else of every step's time together.
nlohmann::json timingsToJson(const std::vector<StepTiming>& timings, int64_t share_of_ns = 0);

}  // namespace cow
