// A timeline of a few ticks for `cow profile`'s Chrome Trace Event file (opens in Perfetto's UI
// and chrome://tracing): spans on tracks, one track per thread plus named ones (house loads).
// While no recorder is active every hook is one relaxed atomic load, so the tick pays nothing.
//
// The pipeline marks each step; the parallel loops of the systems wrap their bodies in traced(),
// so each worker thread's share of a step becomes one span on that thread's track (from its first
// task to its last, with the busy time and task count as arguments).
#pragma once

#include <array>
#include <atomic>
#include <cstdint>
#include <filesystem>
#include <mutex>
#include <string>
#include <utility>
#include <vector>

namespace cow {

// Nanoseconds on the steady clock.
int64_t traceClockNs();

class TraceRecorder {
 public:
  static constexpr int32_t kMaxThreads = 64;  // threads past this are not traced
  // Named tracks are drawn below the threads.
  // A house prepared when needed, its navmesh (built beside its render scene), and the same two
  // for a house prepared ahead (on a background thread, possibly while another one loads).
  static constexpr int32_t kHouseTrack = 1000;
  static constexpr int32_t kNavmeshTrack = 1001;
  static constexpr int32_t kHouseAheadTrack = 1002;
  static constexpr int32_t kNavmeshAheadTrack = 1003;

  TraceRecorder();
  // Starts recording spans from every thread (one recorder at a time). It must be stopped, and
  // outlive every thread that may still be recording into it (a house prepared ahead), before
  // it is destroyed.
  void start();
  void stop();
  static TraceRecorder* active() { return active_.load(std::memory_order_relaxed); }

  // A finished span on `track` (a thread's traceThreadIndex(), or kHouseTrack); any thread.
  void span(int32_t track, std::string name, int64_t start_ns, int64_t end_ns,
            std::string args_json = "");

  // Around one pipeline step run by the calling thread: beginStep clears the workers' tallies,
  // endStep turns each thread's tasks of the step into one span on its track.
  void beginStep();
  void endStep(const std::string& name);
  // A traced() task that ran on the calling thread.
  void task(int64_t start_ns, int64_t end_ns);

  // The Chrome Trace Event JSON ({"traceEvents": [...]}, times in microseconds from the first
  // span): thread and track names as metadata, complete ("X") events. cow::Error naming `path`
  // when it cannot be written.
  std::string chromeTraceJson(const std::string& process_name) const;
  void writeChromeTrace(const std::filesystem::path& path, const std::string& process_name) const;

  struct Span {
    int32_t track;
    std::string name;
    int64_t start_ns, end_ns;
    std::string args_json;  // an object's members without braces, or ""
  };
  const std::vector<Span>& spans() const { return spans_; }

 private:
  // One thread's tasks of the current step; written only by that thread.
  struct Tally {
    int64_t first_ns = -1, last_ns = 0, busy_ns = 0, tasks = 0;
  };
  static std::atomic<TraceRecorder*> active_;
  std::array<Tally, kMaxThreads> tallies_{};
  std::mutex spans_mutex_;
  std::vector<Span> spans_;
  int32_t recording_thread_ = 0;
};

// A small id of the calling thread, 0 for the first that asks (the one that ticks), then 1, 2...
int32_t traceThreadIndex();

// A span on the calling thread's track (or `track`) from construction to destruction, when a
// recorder is active.
class TraceScope {
 public:
  explicit TraceScope(const char* name, int32_t track = -1);
  TraceScope(std::string name, int32_t track);
  ~TraceScope();
  TraceScope(const TraceScope&) = delete;
  TraceScope& operator=(const TraceScope&) = delete;

 private:
  std::string name_;
  int32_t track_;
  int64_t start_ns_ = -1;
};

// A parallel loop's body that reports each task it runs to the active recorder:
// tbb::parallel_for(range, traced([&](const auto& r) {...})).
template <class Body>
auto traced(Body body) {
  return [body = std::move(body)](auto&&... args) {
    TraceRecorder* const recorder = TraceRecorder::active();
    if (recorder == nullptr) return body(std::forward<decltype(args)>(args)...);
    const int64_t start = traceClockNs();
    body(std::forward<decltype(args)>(args)...);
    recorder->task(start, traceClockNs());
  };
}

}  // namespace cow
