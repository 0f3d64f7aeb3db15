#include "io/summary.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "engine/error.hpp"
#include "tests/support/test_support.hpp"

namespace cow {
namespace {

EpisodeResult make(int64_t id, const std::string& category, bool cow, bool habitat, float spl,
                   float soft_spl, float dtg, int32_t steps, float asr, FailureReason reason) {
  EpisodeResult r;
  r.index = id;
  r.episode_id = std::to_string(id);
  r.scene = "house-" + std::to_string(id % 2);
  r.category = category;
  r.success_cow = cow;
  r.success_habitat = habitat;
  r.spl = spl;
  r.soft_spl = soft_spl;
  r.distance_to_goal = dtg;
  r.steps = steps;
  r.path_length = 4;
  r.geodesic_start = 2;
  r.action_success_rate = asr;
  r.ate = 0.002f * static_cast<float>(steps);  // 2 mm of drift a step
  r.stopped = reason != FailureReason::kStepLimit;
  r.failure_reason = reason;
  return r;
}

// An unbalanced hand-made set, headline "cow": three chair episodes, one bed episode, and two
// unreachable ones (bed, sofa) that no mean may count.
//            cow  habitat  spl  soft  dtg  steps  asr
//   chair 1   T     T      0.5  0.5   0.6   10    1
//   chair 2   T     F      1.0  1.0   0.3   20    0.5
//   chair 3   F     F      0    0.25  1.2   60    0.75
//   bed   4   F     F      0    0.15  1.9  100    0.25
// Per category: chair success 2/3, SPL 0.5, SoftSPL 1.75/3, DTG 0.7, steps 30, asr 0.75;
//               bed success 0, SPL 0, SoftSPL 0.15, DTG 1.9, steps 100, asr 0.25.
// Overall (4 episodes): success 0.5, habitat 0.25, SPL 0.375, SoftSPL 1.9/4 = 0.475,
//   DTG 4.0/4 = 1.0, steps 47.5, asr 0.625, ATE (2 mm a step) 0.38/4 = 0.095.
// Class-balanced (2 categories): success 1/3, habitat 1/6, SPL 0.25,
//   SoftSPL (1.75/3 + 0.15)/2 = 0.366667, DTG 1.3, steps 65, asr 0.5, ATE (0.06 + 0.2)/2 = 0.13.
std::vector<EpisodeResult> handSet() {
  return {
      make(1, "chair", true, true, 0.5f, 0.5f, 0.6f, 10, 1.0f, FailureReason::kNone),
      make(2, "chair", true, false, 1.0f, 1.0f, 0.3f, 20, 0.5f, FailureReason::kNone),
      make(3, "chair", false, false, 0.0f, 0.25f, 1.2f, 60, 0.75f, FailureReason::kStoppedFar),
      make(4, "bed", false, false, 0.0f, 0.15f, 1.9f, 100, 0.25f, FailureReason::kStepLimit),
      make(5, "bed", false, false, 0.0f, 0.0f, kInfiniteDistance, 500, 1.0f,
           FailureReason::kUnreachable),
      make(6, "sofa", false, false, 0.0f, 0.0f, kInfiniteDistance, 500, 1.0f,
           FailureReason::kUnreachable),
  };
}

const std::vector<std::string> kOrder = {"chair", "bed", "sofa", "table"};

TEST(MetricsSummary, OverallAndPerCategoryMeans) {
  const auto results = handSet();
  const Summary s = summarize(results, SuccessDefinition::kCow, kOrder);
  EXPECT_EQ(s.episodes, 6);
  EXPECT_EQ(s.unreachable, 2);
  EXPECT_EQ(s.overall.episodes, 4);
  EXPECT_DOUBLE_EQ(s.overall.success, 0.5);
  EXPECT_DOUBLE_EQ(s.overall.success_cow, 0.5);
  EXPECT_DOUBLE_EQ(s.overall.success_habitat, 0.25);
  EXPECT_DOUBLE_EQ(s.overall.spl, 0.375);
  EXPECT_NEAR(s.overall.soft_spl, 0.475, 1e-7);
  EXPECT_NEAR(s.overall.distance_to_goal, 1.0, 1e-7);
  EXPECT_EQ(s.overall.distance_episodes, 4);
  EXPECT_DOUBLE_EQ(s.overall.steps, 47.5);
  EXPECT_DOUBLE_EQ(s.overall.action_success_rate, 0.625);
  EXPECT_NEAR(s.overall.ate, 0.095, 1e-7);  // the unreachable episodes' 1 m is not counted

  // The benchmark's order; "table" had no episode and is left out.
  ASSERT_EQ(s.categories.size(), 3u);
  EXPECT_EQ(s.categories[0].category, "chair");
  EXPECT_EQ(s.categories[1].category, "bed");
  EXPECT_EQ(s.categories[2].category, "sofa");
  const MetricMeans& chair = s.categories[0].means;
  EXPECT_EQ(chair.episodes, 3);
  EXPECT_NEAR(chair.success, 2.0 / 3.0, 1e-12);
  EXPECT_NEAR(chair.success_habitat, 1.0 / 3.0, 1e-12);
  EXPECT_DOUBLE_EQ(chair.spl, 0.5);
  EXPECT_NEAR(chair.soft_spl, 1.75 / 3.0, 1e-12);
  EXPECT_NEAR(chair.distance_to_goal, 0.7, 1e-7);
  EXPECT_DOUBLE_EQ(chair.steps, 30.0);
  EXPECT_DOUBLE_EQ(chair.action_success_rate, 0.75);
  EXPECT_NEAR(chair.ate, 0.06, 1e-7);
  EXPECT_EQ(s.categories[1].means.episodes, 1);
  EXPECT_EQ(s.categories[1].unreachable, 1);
  EXPECT_NEAR(s.categories[1].means.soft_spl, 0.15, 1e-7);
  EXPECT_EQ(s.categories[2].means.episodes, 0);
  EXPECT_EQ(s.categories[2].unreachable, 1);

  EXPECT_EQ(s.failures[static_cast<size_t>(FailureReason::kNone)], 2);
  EXPECT_EQ(s.failures[static_cast<size_t>(FailureReason::kStoppedFar)], 1);
  EXPECT_EQ(s.failures[static_cast<size_t>(FailureReason::kStepLimit)], 1);
  EXPECT_EQ(s.failures[static_cast<size_t>(FailureReason::kUnreachable)], 2);
  EXPECT_EQ(s.failures[static_cast<size_t>(FailureReason::kStoppedNotVisible)], 0);
}

TEST(MetricsSummary, ClassBalancedDiffersFromOverallOnAnUnbalancedSet) {
  const auto results = handSet();
  const Summary s = summarize(results, SuccessDefinition::kCow, kOrder);
  const MetricMeans& cb = s.class_balanced;
  // Mean over chair and bed only: sofa has no reachable episode.
  EXPECT_NEAR(cb.success, 1.0 / 3.0, 1e-12);
  EXPECT_NEAR(cb.success_habitat, 1.0 / 6.0, 1e-12);
  EXPECT_DOUBLE_EQ(cb.spl, 0.25);
  EXPECT_NEAR(cb.soft_spl, (1.75 / 3.0 + 0.15) / 2.0, 1e-7);
  EXPECT_NEAR(cb.distance_to_goal, 1.3, 1e-7);
  EXPECT_DOUBLE_EQ(cb.steps, 65.0);
  EXPECT_DOUBLE_EQ(cb.action_success_rate, 0.5);
  EXPECT_NEAR(cb.ate, 0.13, 1e-7);
  EXPECT_GT(std::abs(cb.success - s.overall.success), 0.1);
  EXPECT_GT(std::abs(cb.spl - s.overall.spl), 0.1);
}

TEST(MetricsSummary, HeadlineHabitat) {
  const auto results = handSet();
  const Summary s = summarize(results, SuccessDefinition::kHabitat);
  EXPECT_DOUBLE_EQ(s.overall.success, 0.25);
  EXPECT_NEAR(s.class_balanced.success, 1.0 / 6.0, 1e-12);
  // With no benchmark order the categories come by name.
  ASSERT_EQ(s.categories.size(), 3u);
  EXPECT_EQ(s.categories[0].category, "bed");
  EXPECT_EQ(s.categories[1].category, "chair");
  EXPECT_EQ(s.categories[2].category, "sofa");
}

TEST(MetricsSummary, IndependentOfResultOrder) {
  auto results = handSet();
  const Summary first = summarize(results, SuccessDefinition::kCow, kOrder);
  const std::string json = summaryJson(first);
  const std::string md = summaryMarkdown(first);
  std::mt19937 rng(7);
  for (int i = 0; i < 10; ++i) {
    std::shuffle(results.begin(), results.end(), rng);
    const Summary s = summarize(results, SuccessDefinition::kCow, kOrder);
    EXPECT_EQ(summaryJson(s), json);
    EXPECT_EQ(summaryMarkdown(s), md);
  }
  // Distances spread over 80 binary orders of magnitude: their double sums are inexact and
  // depend on the order of addition, so only a fixed order gives the same summary.
  std::vector<EpisodeResult> many;
  std::uniform_real_distribution<float> unit(0.0f, 1.0f);
  std::uniform_int_distribution<int> exponent(-60, 20);
  for (int i = 0; i < 200; ++i)
    many.push_back(make(i, i % 3 == 0 ? "bed" : "chair", i % 2 == 0, i % 5 == 0, unit(rng),
                        unit(rng), std::ldexp(unit(rng), exponent(rng)), i, unit(rng),
                        FailureReason::kNone));
  const std::string many_json = summaryJson(summarize(many, SuccessDefinition::kHabitat));
  std::reverse(many.begin(), many.end());
  EXPECT_EQ(summaryJson(summarize(many, SuccessDefinition::kHabitat)), many_json);
  std::shuffle(many.begin(), many.end(), rng);
  EXPECT_EQ(summaryJson(summarize(many, SuccessDefinition::kHabitat)), many_json);
}

TEST(MetricsSummary, RepeatedEpisodeIdIsAnError) {
  auto results = handSet();
  results.push_back(results[2]);
  EXPECT_THROW(summarize(results, SuccessDefinition::kCow), Error);
}

TEST(MetricsSummary, EmptySet) {
  const Summary s = summarize({}, SuccessDefinition::kCow);
  EXPECT_EQ(s.episodes, 0);
  EXPECT_EQ(s.overall.episodes, 0);
  EXPECT_EQ(s.overall.success, 0.0);
  EXPECT_TRUE(s.categories.empty());
  EXPECT_NO_THROW(summaryMarkdown(s));
  EXPECT_NO_THROW(nlohmann::json::parse(summaryJson(s)));
}

bool hasLine(const std::string& text, const std::string& line) {
  std::istringstream in(text);
  std::string l;
  while (std::getline(in, l))
    if (l == line) return true;
  return false;
}

TEST(MetricsSummary, MarkdownTables) {
  const auto results = handSet();
  const std::string md = summaryMarkdown(summarize(results, SuccessDefinition::kCow, kOrder));
  // Columns: Episodes | Success | SPL | SoftSPL | DTG | Success CoW | Success Habitat | Steps |
  // Action success | ATE, percentages to one decimal, metres to two (ATE three; values from
  // handSet()).
  EXPECT_TRUE(hasLine(
      md, "| overall | 4 | 50.0 | 37.5 | 47.5 | 1.00 | 50.0 | 25.0 | 47.5 | 62.5 | 0.095 |"))
      << md;
  EXPECT_TRUE(hasLine(
      md, "| class-balanced | 4 | 33.3 | 25.0 | 36.7 | 1.30 | 33.3 | 16.7 | 65.0 | 50.0 | 0.130 |"))
      << md;
  // Per category: Episodes | Success | SPL | SoftSPL | DTG | Steps | Action success | Unreachable.
  EXPECT_TRUE(hasLine(md, "| chair | 3 | 66.7 | 50.0 | 58.3 | 0.70 | 30.0 | 75.0 | 0 |")) << md;
  EXPECT_TRUE(hasLine(md, "| bed | 1 | 0.0 | 0.0 | 15.0 | 1.90 | 100.0 | 25.0 | 1 |")) << md;
  EXPECT_TRUE(hasLine(md, "| sofa | 0 | - | - | - | - | - | - | 1 |")) << md;
  EXPECT_EQ(md.find("| table |"), std::string::npos);
  EXPECT_LT(md.find("| chair |"), md.find("| bed |"));
  EXPECT_TRUE(hasLine(md, "| unreachable | 2 |")) << md;
  EXPECT_TRUE(hasLine(md, "| success | 2 |")) << md;
  EXPECT_NE(md.find("Headline success: cow"), std::string::npos);
}

TEST(MetricsSummary, JsonFileAndMarkdownFile) {
  testing::TempDir dir("cow-summary");
  const auto results = handSet();
  writeSummary(summarize(results, SuccessDefinition::kCow, kOrder), dir.path());
  std::ifstream in(dir.path() / "summary.json");
  const nlohmann::json j = nlohmann::json::parse(in);
  EXPECT_EQ(j["headline_success"], "cow");
  EXPECT_EQ(j["episodes"], 6);
  EXPECT_EQ(j["unreachable"], 2);
  EXPECT_DOUBLE_EQ(j["overall"]["success"].get<double>(), 0.5);
  EXPECT_DOUBLE_EQ(j["overall"]["spl"].get<double>(), 0.375);
  EXPECT_NEAR(j["class_balanced"]["success"].get<double>(), 1.0 / 3.0, 1e-12);
  ASSERT_EQ(j["categories"].size(), 3u);
  EXPECT_EQ(j["categories"][0]["category"], "chair");
  EXPECT_EQ(j["categories"][0]["episodes"], 3);
  EXPECT_DOUBLE_EQ(j["categories"][0]["spl"].get<double>(), 0.5);
  EXPECT_TRUE(j["categories"][2]["spl"].is_null());  // sofa: nothing to average
  EXPECT_EQ(j["categories"][2]["unreachable"], 1);
  EXPECT_EQ(j["failures"]["success"], 2);
  EXPECT_EQ(j["failures"]["step_limit"], 1);
  EXPECT_TRUE(std::filesystem::exists(dir.path() / "summary.md"));
  EXPECT_THROW(writeSummary(summarize(results, SuccessDefinition::kCow), dir.path() / "no" / "dir"),
               Error);
}

}  // namespace
}  // namespace cow
