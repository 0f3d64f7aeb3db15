#include "engine/pipeline.hpp"

#include <gtest/gtest.h>

#include <chrono>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

namespace cow {
namespace {

constexpr ColumnKey<int32_t> kCounter{"counter"};

struct Trace {
  std::vector<std::string> calls;
};

TEST(Pipeline, RunsStepsInOrderWithTheContext) {
  Table table(3);
  table.add(kCounter);
  Trace trace;

  Pipeline p;
  p.add("first", "reads nothing, writes counter", [&](const StepContext& c) -> int64_t {
     trace.calls.push_back("first@" + std::to_string(c.tick));
     for (int32_t& x : c.table.get(kCounter)) x += 1;
     return c.table.capacity();
   }).add("second", "reads counter, writes counter", [&](const StepContext& c) -> int64_t {
    trace.calls.push_back("second@" + std::to_string(c.tick));
    for (int32_t& x : c.table.get(kCounter)) x *= 10;
    return 500;
  });
  ASSERT_EQ(p.steps().size(), 2u);
  EXPECT_EQ(p.steps()[0].name, "first");
  EXPECT_EQ(p.steps()[1].description, "reads counter, writes counter");

  p.run({table, 0});
  p.run({table, 1});
  EXPECT_EQ(trace.calls, (std::vector<std::string>{"first@0", "second@0", "first@1", "second@1"}));
  // (0 + 1) * 10 = 10, then (10 + 1) * 10 = 110: the order matters.
  for (int32_t x : table.get(kCounter)) EXPECT_EQ(x, 110);

  const std::vector<StepTiming> t = p.timings();
  ASSERT_EQ(t.size(), 2u);
  EXPECT_EQ(t[0].name, "first");
  EXPECT_EQ(t[0].calls, 2);
  EXPECT_EQ(t[0].items, 6);
  EXPECT_EQ(t[1].calls, 2);
  EXPECT_EQ(t[1].items, 1000);
  EXPECT_EQ(p.ticks(), 2);
}

TEST(Pipeline, TimesWallClockPerStep) {
  Table table(1);
  Pipeline p({{"sleepy", "sleeps 3 ms",
               [](const StepContext&) -> int64_t {
                 std::this_thread::sleep_for(std::chrono::milliseconds(3));
                 return 1;
               }},
              {"quick", "does nothing", [](const StepContext&) -> int64_t { return 0; }}});
  for (int i = 0; i < 3; ++i) p.run({table, i});
  const std::vector<StepTiming> t = p.timings();
  EXPECT_GE(t[0].total_ns, 9'000'000);
  EXPECT_LT(t[0].total_ns, 2'000'000'000);  // generous: a loaded machine may oversleep
  EXPECT_LT(t[1].total_ns, t[0].total_ns);
  EXPECT_GE(t[1].total_ns, 0);

  p.resetTimings();
  EXPECT_EQ(p.ticks(), 0);
  for (const StepTiming& s : p.timings()) {
    EXPECT_EQ(s.calls, 0);
    EXPECT_EQ(s.total_ns, 0);
    EXPECT_EQ(s.items, 0);
  }
}

// Hand-made totals whose derived numbers are known: render 3 s over 4 calls with 6e9 items,
// act 1 s over 4 calls.
std::vector<StepTiming> knownTimings() {
  return {{"render", "reads true_pose, writes rgb", 4, 3'000'000'000, 6'000'000'000},
          {"act", "reads action, writes true_pose", 4, 1'000'000'000, 0}};
}

TEST(Pipeline, FormatTimingsShowsDerivedNumbers) {
  const std::string s = formatTimings(knownTimings());
  std::istringstream in(s);
  std::string header, render, act, total;
  std::getline(in, header);
  std::getline(in, render);
  std::getline(in, act);
  std::getline(in, total);
  for (const char* col : {"step", "calls", "total ms", "ms/call", "items/s", "share"})
    EXPECT_NE(header.find(col), std::string::npos) << col;
  EXPECT_EQ(render.rfind("render", 0), 0u);
  EXPECT_NE(render.find("3000.000"), std::string::npos) << render;  // total ms
  EXPECT_NE(render.find("750.0000"), std::string::npos) << render;  // ms per call
  EXPECT_NE(render.find("2e+09"), std::string::npos) << render;     // items per second
  EXPECT_NE(render.find("75.0%"), std::string::npos) << render;     // of the 4 s tick total
  EXPECT_NE(act.find("25.0%"), std::string::npos) << act;
  EXPECT_EQ(total.rfind("total", 0), 0u);
  EXPECT_NE(total.find("4000.000"), std::string::npos) << total;
  EXPECT_NE(total.find("1000.0000"), std::string::npos) << total;
}

TEST(Pipeline, TimingsToJson) {
  const nlohmann::json j = timingsToJson(knownTimings());
  ASSERT_EQ(j.size(), 2u);
  EXPECT_EQ(j[0]["name"], "render");
  EXPECT_EQ(j[0]["calls"], 4);
  EXPECT_DOUBLE_EQ(j[0]["total_ms"].get<double>(), 3000.0);
  EXPECT_DOUBLE_EQ(j[0]["ms_per_call"].get<double>(), 750.0);
  EXPECT_DOUBLE_EQ(j[0]["items_per_s"].get<double>(), 2e9);
  EXPECT_DOUBLE_EQ(j[0]["share"].get<double>(), 0.75);
  EXPECT_DOUBLE_EQ(j[1]["items_per_s"].get<double>(), 0.0);
  EXPECT_DOUBLE_EQ(j[1]["share"].get<double>(), 0.25);
}

TEST(Pipeline, EmptyTimingsFormatWithoutDividingByZero) {
  const std::string s = formatTimings({{"idle", "", 0, 0, 0}});
  EXPECT_NE(s.find("idle"), std::string::npos);
  EXPECT_EQ(s.find("nan"), std::string::npos) << s;
  EXPECT_EQ(s.find("inf"), std::string::npos) << s;
}

using PipelineDeathTest = ::testing::Test;

TEST_F(PipelineDeathTest, DuplicateStepNameIsAProgrammerError) {
  Pipeline p;
  p.add("render", "", [](const StepContext&) -> int64_t { return 0; });
  EXPECT_DEATH(p.add("render", "", [](const StepContext&) -> int64_t { return 0; }),
               "internal error");
}

}  // namespace
}  // namespace cow
