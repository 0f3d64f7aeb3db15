#include "io/summary.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <fstream>
#include <map>

#include <nlohmann/json.hpp>

#include "engine/error.hpp"

namespace cow {
namespace {

using Json = nlohmann::ordered_json;

// Sums in the order results are added (by episode id), so the means are reproducible.
struct Accumulator {
  int64_t episodes = 0;
  int64_t distance_episodes = 0;
  double success = 0, success_cow = 0, success_habitat = 0, spl = 0, soft_spl = 0;
  double distance = 0, steps = 0, action_success = 0, ate = 0;

  void add(const EpisodeResult& r, SuccessDefinition headline) {
    ++episodes;
    const bool s = headline == SuccessDefinition::kCow ? r.success_cow : r.success_habitat;
    success += s ? 1.0 : 0.0;
    success_cow += r.success_cow ? 1.0 : 0.0;
    success_habitat += r.success_habitat ? 1.0 : 0.0;
    spl += r.spl;
    soft_spl += r.soft_spl;
    if (std::isfinite(r.distance_to_goal)) {
      ++distance_episodes;
      distance += r.distance_to_goal;
    }
    steps += r.steps;
    action_success += r.action_success_rate;
    ate += r.ate;
  }

  MetricMeans means() const {
    MetricMeans m;
    m.episodes = episodes;
    m.distance_episodes = distance_episodes;
    if (episodes == 0) return m;
    const double n = static_cast<double>(episodes);
    m.success = success / n;
    m.success_cow = success_cow / n;
    m.success_habitat = success_habitat / n;
    m.spl = spl / n;
    m.soft_spl = soft_spl / n;
    m.distance_to_goal =
        distance_episodes > 0 ? distance / static_cast<double>(distance_episodes) : 0.0;
    m.steps = steps / n;
    m.action_success_rate = action_success / n;
    m.ate = ate / n;
    return m;
  }
};

Json meansJson(const MetricMeans& m) {
  Json j;
  j["episodes"] = m.episodes;
  j["success"] = m.success;
  j["success_cow"] = m.success_cow;
  j["success_habitat"] = m.success_habitat;
  j["spl"] = m.spl;
  j["soft_spl"] = m.soft_spl;
  j["distance_to_goal"] = m.distance_to_goal;
  j["distance_episodes"] = m.distance_episodes;
  j["steps"] = m.steps;
  j["action_success_rate"] = m.action_success_rate;
  j["ate"] = m.ate;
  return j;
}

std::string fixed(double v, int decimals) { return formatFixed(v, decimals); }
std::string percent(double fraction) { return formatPercent(fraction); }

std::string headlineText(SuccessDefinition d) {
  return d == SuccessDefinition::kCow
             ? "cow (STOP close to a goal instance while it is visible, as in RoboTHOR)"
             : "habitat (STOP on a goal view point, as in Habitat ObjectNav)";
}

void writeFile(const std::filesystem::path& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out) throw Error(path.string(), "cannot open for writing");
  out << text;
  out.flush();
  if (!out) throw Error(path.string(), "write failed");
}

}  // namespace

Summary summarize(std::span<const EpisodeResult> results, SuccessDefinition headline,
                  std::span<const std::string> category_order) {
  std::vector<const EpisodeResult*> sorted;
  sorted.reserve(results.size());
  for (const EpisodeResult& r : results) sorted.push_back(&r);
  std::sort(sorted.begin(), sorted.end(),
            [](const EpisodeResult* a, const EpisodeResult* b) { return a->index < b->index; });
  for (size_t i = 1; i < sorted.size(); ++i)
    if (sorted[i]->index == sorted[i - 1]->index)
      throw Error("episode " + sorted[i]->episode_id, "has more than one result");

  Summary s;
  s.headline = headline;
  s.episodes = static_cast<int64_t>(sorted.size());
  Accumulator overall;
  struct PerCategory {
    Accumulator acc;
    int64_t unreachable = 0;
  };
  std::map<std::string, PerCategory> per_category;
  for (const EpisodeResult* r : sorted) {
    ++s.failures[static_cast<size_t>(r->failure_reason)];
    PerCategory& c = per_category[r->category];
    if (r->unreachable()) {
      ++s.unreachable;
      ++c.unreachable;
      continue;
    }
    overall.add(*r, headline);
    c.acc.add(*r, headline);
  }
  s.overall = overall.means();

  // The benchmark's order first, then the rest by name (std::map's order).
  std::vector<std::string> order;
  for (const std::string& name : category_order)
    if (per_category.count(name) != 0 && std::find(order.begin(), order.end(), name) == order.end())
      order.push_back(name);
  for (const auto& [name, c] : per_category)
    if (std::find(order.begin(), order.end(), name) == order.end()) order.push_back(name);

  MetricMeans& cb = s.class_balanced;
  int64_t counted = 0, with_distance = 0;
  for (const std::string& name : order) {
    const PerCategory& c = per_category.at(name);
    CategorySummary cs{name, c.unreachable, c.acc.means()};
    if (cs.means.episodes > 0) {
      ++counted;
      cb.success += cs.means.success;
      cb.success_cow += cs.means.success_cow;
      cb.success_habitat += cs.means.success_habitat;
      cb.spl += cs.means.spl;
      cb.soft_spl += cs.means.soft_spl;
      cb.steps += cs.means.steps;
      cb.action_success_rate += cs.means.action_success_rate;
      cb.ate += cs.means.ate;
      if (cs.means.distance_episodes > 0) {
        ++with_distance;
        cb.distance_to_goal += cs.means.distance_to_goal;
      }
    }
    s.categories.push_back(std::move(cs));
  }
  if (counted > 0) {
    const double n = static_cast<double>(counted);
    cb.success /= n;
    cb.success_cow /= n;
    cb.success_habitat /= n;
    cb.spl /= n;
    cb.soft_spl /= n;
    cb.steps /= n;
    cb.action_success_rate /= n;
    cb.ate /= n;
  }
  if (with_distance > 0) cb.distance_to_goal /= static_cast<double>(with_distance);
  cb.episodes = s.overall.episodes;
  cb.distance_episodes = s.overall.distance_episodes;
  return s;
}

std::string summaryJson(const Summary& s) {
  Json j;
  j["headline_success"] = std::string(toString(s.headline));
  j["episodes"] = s.episodes;
  j["unreachable"] = s.unreachable;
  j["overall"] = meansJson(s.overall);
  j["class_balanced"] = meansJson(s.class_balanced);
  Json categories = Json::array();
  for (const CategorySummary& c : s.categories) {
    Json cj;
    cj["category"] = c.category;
    cj["unreachable"] = c.unreachable;
    const Json means = meansJson(c.means);
    for (auto it = means.begin(); it != means.end(); ++it) {
      const bool count = it.key() == "episodes" || it.key() == "distance_episodes";
      cj[it.key()] = c.means.episodes > 0 || count ? it.value() : Json(nullptr);
    }
    categories.push_back(std::move(cj));
  }
  j["categories"] = std::move(categories);
  Json failures;
  for (int32_t i = 0; i < kFailureReasonCount; ++i) {
    const std::string_view name = toString(static_cast<FailureReason>(i));
    failures[name.empty() ? std::string("success") : std::string(name)] = s.failures[i];
  }
  j["failures"] = std::move(failures);
  if (s.interrupted) {
    j["interrupted"] = true;
    j["planned"] = s.planned;
  }
  return j.dump(2, ' ', false, Json::error_handler_t::replace) + "\n";
}

std::string summaryMarkdown(const Summary& s) {
  std::string md;
  md += "# ObjectNav evaluation\n\n";
  if (s.interrupted)
    md += "**Interrupted** after " + std::to_string(s.episodes) + " of " +
          std::to_string(s.planned) +
          " episodes: the numbers below are of those; `--resume` runs the rest.\n\n";
  md += "Headline success: " + headlineText(s.headline) + ".\n";
  md += "Episodes: " + std::to_string(s.episodes) + ", of which " + std::to_string(s.unreachable) +
        " unreachable (recorded, left out of every mean).\n";
  md += "DTG: geodesic distance from the final position to the nearest goal view point.\n\n";

  md +=
      "| Mean | Episodes | Success (%) | SPL (%) | SoftSPL (%) | DTG (m) | Success CoW (%) "
      "| Success Habitat (%) | Steps | Action success (%) | ATE (m) |\n";
  md += "|---|--:|--:|--:|--:|--:|--:|--:|--:|--:|--:|\n";
  auto headline_row = [&](const std::string& label, const MetricMeans& m) {
    md += "| " + label + " | " + std::to_string(m.episodes) + " | " + percent(m.success) + " | " +
          percent(m.spl) + " | " + percent(m.soft_spl) + " | " + fixed(m.distance_to_goal, 2) +
          " | " + percent(m.success_cow) + " | " + percent(m.success_habitat) + " | " +
          fixed(m.steps, 1) + " | " + percent(m.action_success_rate) + " | " + fixed(m.ate, 3) +
          " |\n";
  };
  headline_row("overall", s.overall);
  headline_row("class-balanced", s.class_balanced);

  md += "\n## Per category\n\n";
  md +=
      "| Category | Episodes | Success (%) | SPL (%) | SoftSPL (%) | DTG (m) | Steps "
      "| Action success (%) | Unreachable |\n";
  md += "|---|--:|--:|--:|--:|--:|--:|--:|--:|\n";
  for (const CategorySummary& c : s.categories) {
    const MetricMeans& m = c.means;
    md += "| " + c.category + " | " + std::to_string(m.episodes) + " | ";
    if (m.episodes > 0)
      md += percent(m.success) + " | " + percent(m.spl) + " | " + percent(m.soft_spl) + " | " +
            fixed(m.distance_to_goal, 2) + " | " + fixed(m.steps, 1) + " | " +
            percent(m.action_success_rate);
    else
      md += "- | - | - | - | - | -";
    md += " | " + std::to_string(c.unreachable) + " |\n";
  }

  md += "\n## Outcomes\n\n| Outcome | Episodes |\n|---|--:|\n";
  for (int32_t i = 0; i < kFailureReasonCount; ++i) {
    const std::string_view name = toString(static_cast<FailureReason>(i));
    md += "| " + (name.empty() ? std::string("success") : std::string(name)) + " | " +
          std::to_string(s.failures[i]) + " |\n";
  }
  return md;
}

void writeSummary(const Summary& summary, const std::filesystem::path& run_dir) {
  writeFile(run_dir / "summary.json", summaryJson(summary));
  writeFile(run_dir / "summary.md", summaryMarkdown(summary));
}

std::string formatFixed(double value, int decimals) {
  char buf[64];
  auto [end, ec] = std::to_chars(buf, buf + sizeof(buf), value, std::chars_format::fixed, decimals);
  COW_ASSERT(ec == std::errc());
  return std::string(buf, end);
}

std::string formatPercent(double fraction) { return formatFixed(100.0 * fraction, 1); }

}  // namespace cow
