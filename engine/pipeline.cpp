#include "engine/pipeline.hpp"

#include <algorithm>
#include <chrono>
#include <cstdio>

#include <nlohmann/json.hpp>

#include "engine/trace.hpp"

namespace cow {

Pipeline::Pipeline(std::vector<Step> steps) {
  for (Step& s : steps) add(std::move(s.name), std::move(s.description), std::move(s.run));
}

Pipeline& Pipeline::add(std::string name, std::string description, StepFunction run) {
  for (const Step& s : steps_) COW_ASSERT(s.name != name);
  COW_ASSERT(run != nullptr);
  steps_.push_back({std::move(name), std::move(description), std::move(run)});
  totals_.emplace_back();
  return *this;
}

void Pipeline::run(const StepContext& context) {
  using Clock = std::chrono::steady_clock;
  TraceRecorder* const trace = TraceRecorder::active();
  for (size_t i = 0; i < steps_.size(); ++i) {
    if (trace != nullptr) trace->beginStep();
    const Clock::time_point start = Clock::now();
    const int64_t items = steps_[i].run(context);
    const Clock::time_point end = Clock::now();
    if (trace != nullptr) {
      const auto ns = [](Clock::time_point t) {
        return std::chrono::duration_cast<std::chrono::nanoseconds>(t.time_since_epoch()).count();
      };
      trace->span(traceThreadIndex(), steps_[i].name, ns(start), ns(end),
                  "\"items\":" + std::to_string(items));
      trace->endStep(steps_[i].name);
    }
    Totals& t = totals_[i];
    t.calls += 1;
    t.total_ns += std::chrono::duration_cast<std::chrono::nanoseconds>(end - start).count();
    t.items += items;
  }
  ++ticks_;
}

std::vector<StepTiming> Pipeline::timings() const {
  std::vector<StepTiming> out;
  out.reserve(steps_.size());
  for (size_t i = 0; i < steps_.size(); ++i)
    out.push_back({steps_[i].name, steps_[i].description, totals_[i].calls, totals_[i].total_ns,
                   totals_[i].items});
  return out;
}

void Pipeline::resetTimings() {
  for (Totals& t : totals_) t = {};
  ticks_ = 0;
}

namespace {

struct Derived {
  double total_ms, ms_per_call, items_per_s, share;
};

Derived derive(const StepTiming& t, int64_t all_ns) {
  Derived d{};
  d.total_ms = static_cast<double>(t.total_ns) * 1e-6;
  d.ms_per_call = t.calls > 0 ? d.total_ms / static_cast<double>(t.calls) : 0.0;
  d.items_per_s =
      t.total_ns > 0 ? static_cast<double>(t.items) * 1e9 / static_cast<double>(t.total_ns) : 0.0;
  d.share = all_ns > 0 ? static_cast<double>(t.total_ns) / static_cast<double>(all_ns) : 0.0;
  return d;
}

int64_t sumNs(const std::vector<StepTiming>& timings) {
  int64_t all = 0;
  for (const StepTiming& t : timings) all += t.total_ns;
  return all;
}

}  // namespace

std::string formatTimings(const std::vector<StepTiming>& timings) {
  size_t width = 5;  // "total"
  for (const StepTiming& t : timings) width = std::max(width, t.name.size());
  const int w = static_cast<int>(width);
  const int64_t all_ns = sumNs(timings);
  std::string out;
  char line[256];
  std::snprintf(line, sizeof(line), "%-*s %8s %12s %10s %12s %7s\n", w, "step", "calls", "total ms",
                "ms/call", "items/s", "share");
  out += line;
  int64_t max_calls = 0;
  for (const StepTiming& t : timings) {
    const Derived d = derive(t, all_ns);
    std::snprintf(line, sizeof(line), "%-*s %8lld %12.3f %10.4f %12.4g %6.1f%%\n", w,
                  t.name.c_str(), static_cast<long long>(t.calls), d.total_ms, d.ms_per_call,
                  d.items_per_s, 100.0 * d.share);
    out += line;
    max_calls = std::max(max_calls, t.calls);
  }
  // The total row's calls are ticks: every step runs once per tick.
  const double all_ms = static_cast<double>(all_ns) * 1e-6;
  std::snprintf(line, sizeof(line), "%-*s %8lld %12.3f %10.4f %12s %6.1f%%\n", w, "total",
                static_cast<long long>(max_calls), all_ms,
                max_calls > 0 ? all_ms / static_cast<double>(max_calls) : 0.0, "-",
                all_ns > 0 ? 100.0 : 0.0);
  out += line;
  return out;
}

nlohmann::json timingsToJson(const std::vector<StepTiming>& timings, int64_t share_of_ns) {
  const int64_t all_ns = share_of_ns > 0 ? share_of_ns : sumNs(timings);
  nlohmann::json out = nlohmann::json::array();
  for (const StepTiming& t : timings) {
    const Derived d = derive(t, all_ns);
    out.push_back({{"name", t.name},
                   {"calls", t.calls},
                   {"total_ms", d.total_ms},
                   {"ms_per_call", d.ms_per_call},
                   {"items", t.items},
                   {"items_per_s", d.items_per_s},
                   {"share", d.share}});
  }
  return out;
}

}  // namespace cow
