#include "engine/trace.hpp"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <set>

#include <nlohmann/json.hpp>

#include "engine/error.hpp"

namespace cow {

std::atomic<TraceRecorder*> TraceRecorder::active_{nullptr};

int64_t traceClockNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

int32_t traceThreadIndex() {
  static std::atomic<int32_t> next{0};
  thread_local const int32_t index = next.fetch_add(1, std::memory_order_relaxed);
  return index;
}

TraceRecorder::TraceRecorder() = default;

void TraceRecorder::start() {
  recording_thread_ = traceThreadIndex();
  TraceRecorder* expected = nullptr;
  COW_ASSERT(active_.compare_exchange_strong(expected, this));
}

void TraceRecorder::stop() {
  TraceRecorder* expected = this;
  COW_ASSERT(active_.compare_exchange_strong(expected, nullptr));
}

void TraceRecorder::span(int32_t track, std::string name, int64_t start_ns, int64_t end_ns,
                         std::string args_json) {
  const std::lock_guard<std::mutex> hold(spans_mutex_);
  spans_.push_back({track, std::move(name), start_ns, end_ns, std::move(args_json)});
}

void TraceRecorder::beginStep() { tallies_.fill(Tally{}); }

void TraceRecorder::task(int64_t start_ns, int64_t end_ns) {
  const int32_t thread = traceThreadIndex();
  if (thread >= kMaxThreads) return;
  Tally& t = tallies_[static_cast<size_t>(thread)];
  if (t.first_ns < 0) t.first_ns = start_ns;
  t.last_ns = std::max(t.last_ns, end_ns);
  t.busy_ns += end_ns - start_ns;
  ++t.tasks;
}

void TraceRecorder::endStep(const std::string& name) {
  // The parallel loops of the step have joined: every thread's tally is complete and visible.
  for (int32_t thread = 0; thread < kMaxThreads; ++thread) {
    const Tally& t = tallies_[static_cast<size_t>(thread)];
    if (t.tasks == 0) continue;
    char args[96];
    std::snprintf(args, sizeof args, "\"busy_ms\":%.4f,\"tasks\":%lld",
                  static_cast<double>(t.busy_ns) * 1e-6, static_cast<long long>(t.tasks));
    span(thread, name + " tasks", t.first_ns, t.last_ns, args);
  }
  tallies_.fill(Tally{});
}

std::string TraceRecorder::chromeTraceJson(const std::string& process_name) const {
  int64_t origin = 0;
  std::set<int32_t> tracks;
  for (const Span& s : spans_) {
    origin = tracks.empty() ? s.start_ns : std::min(origin, s.start_ns);
    tracks.insert(s.track);
  }
  tracks.insert(recording_thread_);
  using nlohmann::json;
  json events = json::array();
  events.push_back({{"ph", "M"},
                    {"pid", 1},
                    {"tid", recording_thread_},
                    {"name", "process_name"},
                    {"args", {{"name", process_name}}}});
  for (int32_t track : tracks) {
    std::string name = track == kHouseTrack          ? "house loads"
                       : track == kNavmeshTrack      ? "house loads: navmesh"
                       : track == kHouseAheadTrack   ? "houses prepared ahead"
                       : track == kNavmeshAheadTrack ? "houses prepared ahead: navmesh"
                       : track == recording_thread_  ? "tick (thread " + std::to_string(track) + ")"
                                                     : "worker thread " + std::to_string(track);
    events.push_back({{"ph", "M"},
                      {"pid", 1},
                      {"tid", track},
                      {"name", "thread_name"},
                      {"args", {{"name", name}}}});
    // The ticking thread first, workers in order, named tracks last.
    const int32_t order = track == recording_thread_ ? -1 : track;
    events.push_back({{"ph", "M"},
                      {"pid", 1},
                      {"tid", track},
                      {"name", "thread_sort_index"},
                      {"args", {{"sort_index", order}}}});
  }
  // Sorted by start, longer spans first, so that viewers nest spans that share a start.
  std::vector<const Span*> order;
  for (const Span& s : spans_) order.push_back(&s);
  std::stable_sort(order.begin(), order.end(), [](const Span* a, const Span* b) {
    if (a->start_ns != b->start_ns) return a->start_ns < b->start_ns;
    return a->end_ns - a->start_ns > b->end_ns - b->start_ns;
  });
  for (const Span* s : order) {
    json e = {{"ph", "X"},
              {"pid", 1},
              {"tid", s->track},
              {"name", s->name},
              {"ts", static_cast<double>(s->start_ns - origin) * 1e-3},
              {"dur", static_cast<double>(s->end_ns - s->start_ns) * 1e-3}};
    if (!s->args_json.empty()) e["args"] = json::parse("{" + s->args_json + "}");
    events.push_back(std::move(e));
  }
  return json{{"traceEvents", events}, {"displayTimeUnit", "ms"}}.dump() + "\n";
}

void TraceRecorder::writeChromeTrace(const std::filesystem::path& path,
                                     const std::string& process_name) const {
  std::ofstream file(path, std::ios::binary | std::ios::trunc);
  file << chromeTraceJson(process_name);
  if (!file.flush()) throw Error(path.string(), "cannot be written");
}

TraceScope::TraceScope(const char* name, int32_t track)
    : track_(track), start_ns_(TraceRecorder::active() != nullptr ? traceClockNs() : -1) {
  if (start_ns_ >= 0) name_ = name;
}

TraceScope::TraceScope(std::string name, int32_t track)
    : name_(std::move(name)),
      track_(track),
      start_ns_(TraceRecorder::active() != nullptr ? traceClockNs() : -1) {}

TraceScope::~TraceScope() {
  TraceRecorder* const recorder = TraceRecorder::active();
  if (start_ns_ < 0 || recorder == nullptr) return;
  recorder->span(track_ >= 0 ? track_ : traceThreadIndex(), std::move(name_), start_ns_,
                 traceClockNs());
}

}  // namespace cow
