// A run's summary from its per-episode results: means overall, per category and class-balanced
// (the mean over categories of the per-category means, so a category with many episodes weighs
// no more than one with few), written as summary.json and as the Markdown tables of summary.md.
// The summary depends only on the set of results, never on their order: they are sorted by
// episode id before anything is summed.
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <vector>

#include "systems/metrics.hpp"

namespace cow {

// Means over a set of episodes; unreachable episodes are never among them.
struct MetricMeans {
  int64_t episodes = 0;  // episodes averaged
  double success = 0;    // the headline definition's success, 0..1
  double success_cow = 0;
  double success_habitat = 0;
  double spl = 0;
  double soft_spl = 0;
  // Over the episodes whose final distance is finite (a position with no path to the goal
  // cannot be averaged); distance_episodes says how many.
  double distance_to_goal = 0;  // metres
  int64_t distance_episodes = 0;
  double steps = 0;
  double action_success_rate = 0;
  double ate = 0;  // the mean of the episodes' absolute trajectory errors, metres
};

struct CategorySummary {
  std::string category;
  int64_t unreachable = 0;  // recorded, left out of `means`
  MetricMeans means;        // means.episodes = 0 when every episode was unreachable
};

inline constexpr int32_t kFailureReasonCount = 6;

struct Summary {
  SuccessDefinition headline = SuccessDefinition::kHabitat;
  int64_t episodes = 0;     // every result, unreachable ones included
  int64_t unreachable = 0;  // left out of every mean (habitat-lab never samples them)
  MetricMeans overall;
  // Each metric's mean over the categories that have an averaged episode; `episodes` is the
  // overall count.
  MetricMeans class_balanced;
  std::vector<CategorySummary> categories;
  // Results per FailureReason (index = its value), unreachable included; [0] counts successes.
  std::array<int64_t, kFailureReasonCount> failures{};
  // Set when the run stopped early (a signal) with `planned` episodes to finish: the summary is
  // of those done, and --resume goes on.
  bool interrupted = false;
  int64_t planned = 0;
};

// Categories come in `category_order` first (the benchmark's order, e.g. Config::categories),
// then any others by name; an ordered category without results is left out. Two results with
// one episode id raise cow::Error("episode <id>", ...).
Summary summarize(std::span<const EpisodeResult> results, SuccessDefinition headline,
                  std::span<const std::string> category_order = {});

// summary.json: {"headline_success", "episodes", "unreachable", "overall", "class_balanced",
// "categories": [{"category", "unreachable", <means>}...], "failures": {"success": n, "step_limit":
// n...}}, means as {"episodes", "success", "success_cow", "success_habitat", "spl", "soft_spl",
// "distance_to_goal", "distance_episodes", "steps", "action_success_rate", "ate"}; fractions in
// 0..1, metres, shortest round-trip doubles; a category's means are null when it has no episode. An
// interrupted run's has "interrupted": true and "planned": <episodes it was to finish> too.
std::string summaryJson(const Summary& summary);
// summary.md: a headline table (overall and class-balanced rows), a per-category table and the
// failure counts. Success, SPL, SoftSPL and action success in percent with one decimal;
// distance to goal in metres with two; steps with one; ATE (headline table) in metres with three.
std::string summaryMarkdown(const Summary& summary);

// The number formats of summary.md, for every other view of the same numbers (the HTML report):
// fixed decimals, locale-independent and correctly rounded; a fraction as a percent with one.
std::string formatFixed(double value, int decimals);
std::string formatPercent(double fraction);
// Writes summary.json and summary.md into `run_dir` (which must exist); cow::Error naming the
// file when one cannot be written.
void writeSummary(const Summary& summary, const std::filesystem::path& run_dir);

}  // namespace cow
