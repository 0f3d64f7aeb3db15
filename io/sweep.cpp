#include "io/sweep.hpp"

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <utility>

#include "engine/config.hpp"
#include "engine/error.hpp"
#include "engine/log.hpp"
#include "engine/shared_files.hpp"
#include "io/report.hpp"
#include "io/run_folder.hpp"
#include "io/summary.hpp"

namespace cow {
namespace fs = std::filesystem;

std::vector<SweepAxis> parseSweepAxes(const std::vector<std::string>& assignments) {
  std::vector<SweepAxis> axes;
  for (const std::string& assignment : assignments) {
    const size_t eq = assignment.find('=');
    if (eq == std::string::npos || eq == 0)
      throw Error("--sweep", "expected KEY=V1,V2,..., got '" + assignment + "'");
    const std::string key = assignment.substr(0, eq);
    auto axis =
        std::find_if(axes.begin(), axes.end(), [&](const SweepAxis& a) { return a.key == key; });
    if (axis == axes.end()) axis = axes.insert(axes.end(), SweepAxis{key, {}});
    std::string_view rest = std::string_view(assignment).substr(eq + 1);
    while (true) {
      const size_t comma = std::min(rest.find(','), rest.size());
      const std::string value(rest.substr(0, comma));
      if (value.empty()) throw Error("--sweep", key + ": an empty value in '" + assignment + "'");
      if (std::find(axis->values.begin(), axis->values.end(), value) != axis->values.end())
        throw Error("--sweep", key + ": value '" + value + "' given twice");
      axis->values.push_back(value);
      if (comma == rest.size()) break;
      rest.remove_prefix(comma + 1);
    }
  }
  return axes;
}

std::vector<SweepPoint> sweepPoints(const std::vector<SweepAxis>& axes) {
  std::vector<SweepPoint> points(1);
  for (const SweepAxis& axis : axes) {
    std::vector<SweepPoint> next;
    for (const SweepPoint& p : points)
      for (const std::string& value : axis.values) {
        SweepPoint q = p;
        std::string shown = value;
        std::replace(shown.begin(), shown.end(), '/', '_');
        q.name += (q.name.empty() ? "" : ",") + axis.key + "=" + shown;
        q.assignments.push_back(axis.key + "=" + value);
        next.push_back(std::move(q));
      }
    points = std::move(next);
  }
  return points;
}

std::string sweepMarkdown(const std::vector<SweepPoint>& points,
                          const std::vector<Summary>& summaries) {
  std::string md =
      "# Sweep\n\n| Run | Episodes | Success (%) | SPL (%) | SoftSPL (%) | ATE (m) | Steps "
      "| Action success (%) |\n|---|--:|--:|--:|--:|--:|--:|--:|\n";
  for (size_t i = 0; i < points.size() && i < summaries.size(); ++i) {
    const MetricMeans& m = summaries[i].overall;
    md += "| " + points[i].name + " | " + std::to_string(m.episodes) + " | " +
          formatPercent(m.success) + " | " + formatPercent(m.spl) + " | " +
          formatPercent(m.soft_spl) + " | " + formatFixed(m.ate, 3) + " | " +
          formatFixed(m.steps, 1) + " | " + formatPercent(m.action_success_rate) + " |" +
          (summaries[i].interrupted ? " (interrupted)" : "") + "\n";
  }
  return md;
}

int runSweep(const EvaluationOptions& base, const std::vector<SweepAxis>& axes,
             const EvaluationHooks& hooks) {
  COW_ASSERT(hooks.peers == nullptr);
  const std::vector<SweepPoint> points = sweepPoints(axes);
  // Every combination's config before the first runs: a bad value fails here, not hours in.
  for (const SweepPoint& p : points) {
    Config config = presetConfig(base.preset);
    for (const std::string& assignment : base.overrides) applyOverride(config, assignment);
    for (const std::string& assignment : p.assignments) applyOverride(config, assignment);
  }
  const fs::path out = base.out;
  prepareOutputDir(out, "--out");
  std::vector<Summary> summaries;
  std::vector<fs::path> dirs;
  int signal = 0;
  for (const SweepPoint& p : points) {
    logInfo("cow eval --sweep: " + p.name + " (" + std::to_string(summaries.size() + 1) + " of " +
            std::to_string(points.size()) + ")");
    EvaluationOptions options = base;
    options.out = (out / p.name).string();
    options.overrides.insert(options.overrides.end(), p.assignments.begin(), p.assignments.end());
    EvaluationOutcome outcome = runEvaluation(options, hooks);
    summaries.push_back(std::move(outcome.summary));
    dirs.push_back(options.out);
    if ((signal = outcome.signal) != 0) break;
  }
  const std::string md = sweepMarkdown(points, summaries);
  writeFileAtomically(out / "sweep.md", md);
  if (base.report) writeRunReport(dirs, out / "report.html");
  std::printf("\n%s\nsweep in %s (a run folder per combination, sweep.md%s)\n", md.c_str(),
              out.string().c_str(), base.report ? ", report.html" : "");
  return signal;
}

}  // namespace cow
