// episodes.jsonl: the line format, exact float round trips, every malformed line named, and
// the file's reader, writer and appending log.
#include "io/episodes.hpp"

#include <gtest/gtest.h>

#include <bit>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include "engine/error.hpp"
#include "tests/support/test_support.hpp"

namespace cow {
namespace {

constexpr float kInf = kInfiniteDistance;

EpisodeResult sampleResult() {
  EpisodeResult r;
  r.episode_id = "ep \"42\"";
  r.index = 42;
  r.scene = "robothor-like/val/0003";
  r.category = "AlarmClock";
  r.success_cow = true;
  r.success_habitat = false;
  r.spl = 0.5f;
  r.soft_spl = 0.1f;
  r.distance_to_goal = 1.25f;
  r.steps = 37;
  r.path_length = 6.0f;
  r.geodesic_start = 3.0f;
  r.action_success_rate = 0.75f;
  r.ate = 0.125f;
  r.stopped = true;
  r.failure_reason = FailureReason::kNone;
  r.fallbacks = {2, 1, 0};
  return r;
}

TEST(EpisodesJsonLine, FixedKeyOrderAndShortestFloats) {
  // The documented format, written out by hand.
  EXPECT_EQ(
      toJsonLine(sampleResult()),
      "{\"episode_id\":\"ep "
      "\\\"42\\\"\",\"index\":42,\"scene\":\"robothor-like/val/0003\",\"category\":\"AlarmClock\","
      "\"success_cow\":true,\"success_habitat\":false,\"spl\":0.5,\"soft_spl\":0.1,"
      "\"distance_to_goal\":1.25,\"steps\":37,\"path_length\":6,\"geodesic_start\":3,"
      "\"action_success_rate\":0.75,\"ate\":0.125,\"stopped\":true,\"failure_reason\":\"\","
      "\"retargets\":2,\"goal_frontiers\":1,\"map_resets\":0}");
}

TEST(EpisodesJsonLine, RoundTrip) {
  EpisodeResult r = sampleResult();
  EXPECT_EQ(parseJsonLine(toJsonLine(r), "x:1"), r);

  r.scene = "odd \"name\" with \\ and\ttab";
  r.distance_to_goal = kInf;  // written as null
  r.geodesic_start = kInf;
  r.failure_reason = FailureReason::kUnreachable;
  r.spl = 0;
  const std::string line = toJsonLine(r);
  EXPECT_NE(line.find("\"distance_to_goal\":null"), std::string::npos);
  EXPECT_EQ(line.find('\n'), std::string::npos);
  EXPECT_EQ(parseJsonLine(line, "x:1"), r);

  for (FailureReason f :
       {FailureReason::kStepLimit, FailureReason::kStoppedFar, FailureReason::kStoppedNotVisible}) {
    r.failure_reason = f;
    EXPECT_EQ(parseJsonLine(toJsonLine(r), "x:1").failure_reason, f);
  }
}

TEST(EpisodesJsonLine, FloatsReadBackBitExact) {
  std::mt19937 rng(1234);
  std::uniform_real_distribution<float> unit(0.0f, 1.0f);
  std::uniform_real_distribution<float> metres(0.0f, 80.0f);
  EpisodeResult r = sampleResult();
  for (int i = 0; i < 2000; ++i) {
    r.spl = unit(rng);
    r.soft_spl = unit(rng);
    r.action_success_rate = unit(rng);
    r.ate = metres(rng) * 1e-2f;
    r.distance_to_goal = metres(rng);
    r.path_length = metres(rng) * 1e3f;
    r.geodesic_start = metres(rng) * 1e-6f;
    const EpisodeResult back = parseJsonLine(toJsonLine(r), "x:1");
    ASSERT_EQ(std::bit_cast<uint32_t>(back.spl), std::bit_cast<uint32_t>(r.spl));
    ASSERT_EQ(std::bit_cast<uint32_t>(back.soft_spl), std::bit_cast<uint32_t>(r.soft_spl));
    ASSERT_EQ(std::bit_cast<uint32_t>(back.action_success_rate),
              std::bit_cast<uint32_t>(r.action_success_rate));
    ASSERT_EQ(std::bit_cast<uint32_t>(back.ate), std::bit_cast<uint32_t>(r.ate));
    ASSERT_EQ(std::bit_cast<uint32_t>(back.distance_to_goal),
              std::bit_cast<uint32_t>(r.distance_to_goal));
    ASSERT_EQ(std::bit_cast<uint32_t>(back.path_length), std::bit_cast<uint32_t>(r.path_length));
    ASSERT_EQ(std::bit_cast<uint32_t>(back.geodesic_start),
              std::bit_cast<uint32_t>(r.geodesic_start));
  }
}

TEST(EpisodesJsonLine, AcceptsAnyKeyOrderAndIntegersForFloats) {
  const EpisodeResult r = parseJsonLine(
      "{\"failure_reason\":\"step_limit\",\"stopped\":false,\"action_success_rate\":1,\"ate\":0,"
      "\"geodesic_start\":2.5,\"path_length\":10,\"steps\":500,\"distance_to_goal\":2e0,"
      "\"soft_spl\":0.2,\"spl\":0,\"success_habitat\":false,\"success_cow\":false,"
      "\"category\":\"bed\",\"scene\":\"h\",\"index\":3,\"episode_id\":\"3\","
      "\"map_resets\":4,\"goal_frontiers\":0,\"retargets\":1}",
      "x:1");
  EXPECT_EQ(r.index, 3);
  EXPECT_EQ(r.episode_id, "3");
  EXPECT_EQ(r.steps, 500);
  EXPECT_EQ(r.path_length, 10.0f);
  EXPECT_EQ(r.distance_to_goal, 2.0f);
  EXPECT_EQ(r.soft_spl, 0.2f);
  EXPECT_EQ(r.failure_reason, FailureReason::kStepLimit);
  EXPECT_EQ(r.fallbacks, (PolicyFallbackCounts{1, 0, 4}));
}

// The message must name the place and say what is wrong.
void expectLineError(const std::string& line, const std::string& fragment) {
  try {
    parseJsonLine(line, "run/episodes.jsonl:9");
    ADD_FAILURE() << "no error for " << line;
  } catch (const Error& e) {
    const std::string what = e.what();
    EXPECT_EQ(e.where(), "run/episodes.jsonl:9");
    EXPECT_EQ(what.rfind("run/episodes.jsonl:9: ", 0), 0u) << what;
    EXPECT_NE(what.find(fragment), std::string::npos) << what;
  }
}

TEST(EpisodesJsonLine, MalformedLinesAreErrors) {
  std::string good = toJsonLine(sampleResult());
  expectLineError(good.substr(0, good.size() - 5), "parse error");  // torn write
  expectLineError("", "parse error");
  expectLineError("[1,2]", "array");
  expectLineError("17", "expected an object");
  expectLineError("{\"episode_id\":\"42\",\"index\":42}", "scene: missing");
  // The good line with one field's text replaced: {field as written, replacement, error}.
  const struct {
    const char* from;
    const char* to;
    const char* error;
  } edits[] = {
      {"\"steps\":37", "\"steps\":\"37\"", "steps: expected an integer"},
      {"\"spl\":0.5", "\"spl\":{}", "nested object"},
      {"\"failure_reason\":\"\"", "\"failure_reason\":\"lost\"", "unknown reason 'lost'"},
      {"{", "{\"colour\":1,", "unknown key 'colour'"},
      {"{", "{\"steps\":1,", "'steps' appears twice"},
      {"\"spl\":0.5", "\"spl\":-0.5", "spl: must be finite and non-negative"},
      {"\"spl\":0.5", "\"spl\":1.5", "at most 1"},
      {"\"spl\":0.5", "\"spl\":null", "spl: expected a number"},
      {"\"index\":42", "\"index\":-4", "index: out of range"},
      {"\"index\":42", "\"index\":\"42\"", "index: expected an integer"},
      {"\"episode_id\":\"ep \\\"42\\\"\"", "\"episode_id\":7", "episode_id: expected a string"},
      {"\"stopped\":true", "\"stopped\":1", "stopped: expected true or false"},
      {"\"goal_frontiers\":1", "\"goal_frontiers\":-1", "goal_frontiers: out of range"},
      {"\"map_resets\":0", "\"map_resets\":0.5", "map_resets: expected an integer"},
      {",\"retargets\":2", "", "retargets: missing"},
  };
  for (const auto& edit : edits) {
    std::string s = good;
    const size_t at = s.find(edit.from);
    ASSERT_NE(at, std::string::npos) << edit.from;
    s.replace(at, std::strlen(edit.from), edit.to);
    expectLineError(s, edit.error);
  }
  expectLineError(good + " x", "parse error");
}

TEST(EpisodesFile, WriteReadAndNameTheBadLine) {
  testing::TempDir dir("cow-metrics");
  const auto path = dir.path() / "episodes.jsonl";
  std::vector<EpisodeResult> results;
  for (int i = 0; i < 3; ++i) {
    EpisodeResult r = sampleResult();
    r.index = 10 + i;
    r.episode_id = "e" + std::to_string(10 + i);
    r.steps = 5 * i;
    results.push_back(r);
  }
  writeEpisodes(path, results);
  EXPECT_EQ(readEpisodes(path), results);

  {
    EpisodeLog log(path);  // appends
    EpisodeResult r = sampleResult();
    r.index = 99;
    log.write(r);
  }
  const auto four = readEpisodes(path);
  ASSERT_EQ(four.size(), 4u);
  EXPECT_EQ(four[3].index, 99);

  {
    std::ofstream out(path, std::ios::app);
    out << "\n";                                         // line 5: blank, skipped
    out << "{\"episode_id\":\"100\",\"scene\":\"h\"\n";  // line 6: torn
  }
  try {
    readEpisodes(path);
    ADD_FAILURE() << "no error";
  } catch (const Error& e) {
    EXPECT_EQ(e.where(), path.string() + ":6");
  }

  writeEpisodes(path, {results[0], results[1], results[0]});
  try {
    readEpisodes(path);
    ADD_FAILURE() << "no error";
  } catch (const Error& e) {
    EXPECT_EQ(e.where(), path.string() + ":3");
    EXPECT_NE(std::string(e.what()).find("episode e10 (index 10) appears twice"),
              std::string::npos);
  }
  EXPECT_THROW(readEpisodes(dir.path() / "missing.jsonl"), Error);
}

}  // namespace
}  // namespace cow
