// cow profile end to end on a small generated dataset (two houses): a line, a table row and a
// page entry per configuration, a trace with every system on the ticking thread, worker tasks and
// the house loads on their own track, and bad options as one clear line with nothing written.
#include <algorithm>
#include <map>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "tests/support/text_support.hpp"
#include "tests/tools/cli_runner.hpp"

namespace {

namespace fs = std::filesystem;
using cow::testing::readFile;
using cow::testing::Result;

using cow::testing::occurrences;

class ProfileTest : public cow::testing::SmallDatasetTest {
 protected:
  Result profile(const std::string& extra) {
    return cow("profile --preset robothor-like --episodes " + dataset().string() + " --out " +
               (dir_ / "profile").string() + " --max-steps 40 " + extra);
  }
};

TEST_F(ProfileTest, WritesLinesTableTraceAndPage) {
  const Result r = profile("--batch 2,6 --threads 1,2 --seconds 0.3 --trace-ticks 3");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const fs::path out = dir_ / "profile";

  std::istringstream lines(readFile(out / "profile.jsonl"));
  std::vector<std::pair<int, int>> configurations;
  std::set<std::string> systems;
  for (std::string line; std::getline(lines, line);) {
    const nlohmann::json j = nlohmann::json::parse(line);
    configurations.emplace_back(j["threads"].get<int>(), j["batch"].get<int>());
    EXPECT_EQ(j["preset"], "robothor-like");
    EXPECT_EQ(j["localizer"], "oracle");
    EXPECT_EQ(j["explorer"], "fbe");
    EXPECT_GE(j["seconds"].get<double>(), 0.3);
    EXPECT_GE(j["ticks"].get<int>(), 30);  // the default --min-ticks
    EXPECT_GT(j["steps"].get<int64_t>(), 0);
    EXPECT_NEAR(j["steps_per_s"].get<double>(),
                j["steps"].get<double>() / j["seconds"].get<double>(), 1e-6);
    EXPECT_GT(j["bytes_per_slot"].get<int64_t>(), 100000);
    // The first houses load in the warm-up tick: at least one, at most the two there are.
    EXPECT_GE(j["warmup_houses_prepared"].get<int>(), 1);
    EXPECT_LE(j["warmup_houses_prepared"].get<int>(), 2);
    EXPECT_GT(j["ms_per_house"].get<double>(), 0);
    for (const nlohmann::json& s : j["systems"]) {
      systems.insert(s["name"].get<std::string>());
      EXPECT_EQ(s["calls"], j["ticks"]) << s["name"];
    }
  }
  EXPECT_EQ(configurations, (std::vector<std::pair<int, int>>{{1, 2}, {1, 6}, {2, 2}, {2, 6}}));
  EXPECT_EQ(systems, (std::set<std::string>{"act", "metrics", "render", "failure_check", "odometry",
                                            "localize", "mapping", "policy"}));

  // The table: a header naming the systems and one row per configuration.
  EXPECT_NE(r.out.find("steps/s"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("failure_check"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("trace.json"), std::string::npos) << r.out;

  // The trace: 2 threads, batch 6, its first three ticks (the warm-up's house loads included).
  const nlohmann::json trace = nlohmann::json::parse(readFile(out / "trace.json"));
  std::map<int64_t, std::string> tracks;
  std::map<std::string, std::set<int64_t>> tracks_of;
  int64_t ticks = 0;
  for (const nlohmann::json& e : trace["traceEvents"]) {
    if (e["ph"] == "M" && e["name"] == "thread_name")
      tracks[e["tid"].get<int64_t>()] = e["args"]["name"].get<std::string>();
    if (e["ph"] != "X") continue;
    const std::string name = e["name"];
    tracks_of[name.rfind("load ", 0) == 0 ? "load" : name].insert(e["tid"].get<int64_t>());
    ticks += name == "tick";
  }
  EXPECT_EQ(ticks, 3);
  // Perfetto draws a track's spans as a stack: on each track two spans either nest or are
  // disjoint, never overlap in part.
  std::map<int64_t, std::vector<std::pair<double, double>>> spans_of;
  for (const nlohmann::json& e : trace["traceEvents"])
    if (e["ph"] == "X")
      spans_of[e["tid"].get<int64_t>()].emplace_back(
          e["ts"].get<double>(), e["ts"].get<double>() + e["dur"].get<double>());
  for (const auto& [track, spans] : spans_of)
    for (size_t i = 0; i < spans.size(); ++i)
      for (size_t k = i + 1; k < spans.size(); ++k) {
        const auto [a0, a1] = spans[i];
        const auto [b0, b1] = spans[k];
        const bool disjoint = a1 <= b0 || b1 <= a0;
        const bool nested = (a0 <= b0 && b1 <= a1) || (b0 <= a0 && a1 <= b1);
        EXPECT_TRUE(disjoint || nested) << "track " << track << ": spans " << i << " and " << k;
      }
  const int64_t house_track = 1000;
  EXPECT_EQ(tracks.at(house_track), "house loads");
  for (const char* span :
       {"load", "read scene", "render scene", "textures", "texel pool", "shading records", "BVH"})
    EXPECT_EQ(tracks_of[span], std::set<int64_t>{house_track}) << span;
  // The navmesh is built beside the render scene, on a track of its own.
  const int64_t navmesh_track = 1001;
  EXPECT_EQ(tracks.at(navmesh_track), "house loads: navmesh");
  EXPECT_EQ(tracks_of["navmesh"], std::set<int64_t>{navmesh_track});
  for (const std::string& s : systems) {
    EXPECT_EQ(tracks_of[s].size(), 1u) << s << " is a span on the ticking thread";
    EXPECT_EQ(tracks_of[s].count(house_track), 0u) << s;
  }
  // The parallel systems' tasks, on one or both of the two threads.
  for (const char* s : {"render tasks", "mapping tasks", "policy tasks"}) {
    EXPECT_GE(tracks_of[s].size(), 1u) << s;
    EXPECT_LE(tracks_of[s].size(), 2u) << s;
  }

  // The page: both charts and every configuration.
  const std::string page = readFile(out / "profile.html");
  EXPECT_NE(page.find("Steps per second against batch size"), std::string::npos);
  EXPECT_NE(page.find("by system"), std::string::npos);
  EXPECT_EQ(page.find("http"), std::string::npos) << "nothing fetched";
  for (const char* name :
       {"1 thread, batch 2", "1 thread, batch 6", "2 threads, batch 2", "2 threads, batch 6"})
    EXPECT_NE(page.find(name), std::string::npos) << name;
  EXPECT_EQ(occurrences(page, "<polyline"), 2u) << "a line per thread count";
  // cow report draws the same page again from profile.jsonl.
  const Result again = cow("report " + out.string() + " --out " + (dir_ / "again.html").string());
  ASSERT_EQ(again.exit_code, 0) << again.err;
  EXPECT_EQ(readFile(dir_ / "again.html"), page);
  const Result beside = cow("report " + out.string() + " " + out.string());
  EXPECT_EQ(beside.exit_code, 2);
  EXPECT_NE(beside.err.find("is a cow profile folder"), std::string::npos) << beside.err;
}

TEST_F(ProfileTest, BadOptionsAreOneLineAndWriteNothing) {
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"--batch 0", "cow: --batch: batch sizes are at least 1, got 0\n"},
      {"--threads 1,-2", "cow: --threads: thread counts are 0 (all cores) or more, got -2\n"},
      {"--seconds 0", "cow: --seconds: must be more than 0\n"},
      {"--min-ticks 0", "cow: --min-ticks: must be at least 1\n"},
      {"--trace-ticks -1", "cow: --trace-ticks: must be at least 0\n"},
      {"--explorer python", ""},
      {"--localizer nope", ""},
  };
  for (const auto& [args, message] : cases) {
    const Result r = profile(args);
    EXPECT_EQ(r.exit_code, 2) << args;
    if (!message.empty()) {
      EXPECT_EQ(r.err, message) << args;
    }
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << args << ": " << r.err;
    EXPECT_EQ(r.err.rfind("cow: ", 0), 0u) << r.err;
    EXPECT_FALSE(fs::exists(dir_ / "profile")) << args;
  }
  const Result missing = cow("profile --episodes " + (dir_ / "none.json.gz").string() + " --out " +
                             (dir_ / "profile").string());
  EXPECT_EQ(missing.exit_code, 2);
  EXPECT_NE(missing.err.find("none.json.gz"), std::string::npos) << missing.err;
  EXPECT_FALSE(fs::exists(dir_ / "profile"));
}

}  // namespace
