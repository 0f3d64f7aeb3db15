// The trace recorder: nothing is recorded while none is active, a pipeline step becomes one span
// on the ticking thread and one span of its tasks on every thread that ran some, and the Chrome
// Trace Event JSON names its tracks and nests spans by time.
#include "engine/trace.hpp"

#include <gtest/gtest.h>
#include <oneapi/tbb/blocked_range.h>
#include <oneapi/tbb/parallel_for.h>

#include <atomic>
#include <chrono>
#include <map>
#include <set>
#include <string>
#include <thread>

#include <nlohmann/json.hpp>

#include "engine/pipeline.hpp"
#include "engine/threads.hpp"

namespace cow {
namespace {

constexpr int32_t kItems = 48;

// A step whose every item is its own task and takes a little time.
int64_t parallelStep(std::atomic<int32_t>& done) {
  tbb::parallel_for(tbb::blocked_range<int32_t>(0, kItems, 1),
                    traced([&](const tbb::blocked_range<int32_t>& r) {
                      for (int32_t i = r.begin(); i < r.end(); ++i) {
                        std::this_thread::sleep_for(std::chrono::microseconds(200));
                        done.fetch_add(1);
                      }
                    }),
                    tbb::simple_partitioner());
  return kItems;
}

TEST(Trace, NothingIsRecordedWithoutAnActiveRecorder) {
  TraceRecorder recorder;
  std::atomic<int32_t> done{0};
  Pipeline p;
  p.add("work", "", [&](const StepContext&) { return parallelStep(done); });
  Table table(1);
  p.run({table});
  EXPECT_EQ(done.load(), kItems);  // the traced body ran every item
  { const TraceScope scope("unseen", TraceRecorder::kHouseTrack); }
  EXPECT_TRUE(recorder.spans().empty());
  EXPECT_EQ(TraceRecorder::active(), nullptr);
}

TEST(Trace, AStepIsOneSpanAndItsTasksOneSpanPerThread) {
  const ThreadLimit limit(2);
  std::atomic<int32_t> done{0};
  Pipeline p;
  p.add("work", "", [&](const StepContext&) { return parallelStep(done); });
  p.add("serial", "", [](const StepContext&) { return int64_t{3}; });
  Table table(1);
  TraceRecorder recorder;
  recorder.start();
  EXPECT_EQ(TraceRecorder::active(), &recorder);
  p.run({table});
  recorder.stop();
  EXPECT_EQ(TraceRecorder::active(), nullptr);
  p.run({table});  // not recorded
  EXPECT_EQ(done.load(), 2 * kItems);

  const int32_t me = traceThreadIndex();
  const TraceRecorder::Span* work = nullptr;
  const TraceRecorder::Span* serial = nullptr;
  int64_t tasks = 0;
  std::set<int32_t> task_tracks;
  for (const TraceRecorder::Span& s : recorder.spans()) {
    if (s.name == "work") work = &s;
    if (s.name == "serial") serial = &s;
  }
  ASSERT_NE(work, nullptr);
  ASSERT_NE(serial, nullptr);
  EXPECT_EQ(work->track, me);
  EXPECT_EQ(work->args_json, "\"items\":48");
  EXPECT_EQ(serial->args_json, "\"items\":3");
  EXPECT_LE(work->end_ns, serial->start_ns);
  for (const TraceRecorder::Span& s : recorder.spans()) {
    if (s.name != "work tasks") continue;
    EXPECT_TRUE(task_tracks.insert(s.track).second) << "one span per thread";
    // Within the step, busy at most the span's length.
    EXPECT_GE(s.start_ns, work->start_ns);
    EXPECT_LE(s.end_ns, work->end_ns);
    const nlohmann::json args = nlohmann::json::parse("{" + s.args_json + "}");
    tasks += args["tasks"].get<int64_t>();
    EXPECT_LE(args["busy_ms"].get<double>() * 1e6, static_cast<double>(s.end_ns - s.start_ns) + 1);
    EXPECT_GE(args["busy_ms"].get<double>(), 0.2 * args["tasks"].get<double>() * 0.9);
  }
  EXPECT_EQ(tasks, kItems) << "every task counted once";
  EXPECT_GE(task_tracks.size(), 1u);
  EXPECT_LE(task_tracks.size(), 2u);  // at most the two threads allowed
  for (const TraceRecorder::Span& s : recorder.spans()) EXPECT_NE(s.name, "serial tasks");
}

TEST(Trace, ChromeTraceNamesTracksAndOrdersSpans) {
  TraceRecorder recorder;
  recorder.start();
  {
    const TraceScope outer("load house", TraceRecorder::kHouseTrack);
    const TraceScope inner("navmesh", TraceRecorder::kHouseTrack);
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  { const TraceScope tick("tick"); }
  recorder.stop();
  ASSERT_EQ(recorder.spans().size(), 3u);
  const nlohmann::json trace = nlohmann::json::parse(recorder.chromeTraceJson("test run"));
  const nlohmann::json& events = trace.at("traceEvents");
  std::map<int64_t, std::string> names;
  std::string process;
  double last_ts = -1;
  std::vector<std::string> order;
  for (const nlohmann::json& e : events) {
    if (e["ph"] == "M" && e["name"] == "thread_name")
      names[e["tid"].get<int64_t>()] = e["args"]["name"].get<std::string>();
    if (e["ph"] == "M" && e["name"] == "process_name") process = e["args"]["name"];
    if (e["ph"] != "X") continue;
    EXPECT_GE(e["ts"].get<double>(), last_ts);
    EXPECT_GE(e["dur"].get<double>(), 0);
    last_ts = e["ts"].get<double>();
    order.push_back(e["name"]);
  }
  EXPECT_EQ(process, "test run");
  EXPECT_EQ(names.at(TraceRecorder::kHouseTrack), "house loads");
  EXPECT_EQ(names.at(traceThreadIndex()).rfind("tick", 0), 0u);
  // The house load and its navmesh share a start: the longer comes first, so it encloses.
  ASSERT_EQ(order.size(), 3u);
  EXPECT_EQ(order[0], "load house");
  EXPECT_EQ(order[1], "navmesh");
  EXPECT_EQ(order[2], "tick");
}

}  // namespace
}  // namespace cow
