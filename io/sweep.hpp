// cow eval --sweep: one evaluation per combination of config values, each a whole run folder
// of its own (OUT/<key=value,...>/, resumable on its own), then one report comparing them all
// (OUT/report.html) and a table of their headline means (OUT/sweep.md, printed too).
#pragma once

#include <string>
#include <vector>

#include "io/evaluation.hpp"

namespace cow {

// One swept key and its values, in the order given.
struct SweepAxis {
  std::string key;
  std::vector<std::string> values;
};

// `--sweep KEY=V1,V2,...` assignments: a key given twice adds its values. A value cannot hold a
// comma (list-valued keys are not swept). cow::Error("--sweep", ...) for a malformed one, an
// empty or repeated value.
std::vector<SweepAxis> parseSweepAxes(const std::vector<std::string>& assignments);

// One combination: the folder it runs in (below --out) and its assignments, one per axis.
struct SweepPoint {
  std::string name;  // "key=value,key=value" ('/' in a value written as '_')
  std::vector<std::string> assignments;
};
// Every combination, the first axis varying slowest.
std::vector<SweepPoint> sweepPoints(const std::vector<SweepAxis>& axes);

// sweep.md: a row per combination with its episodes, Success, SPL, SoftSPL, ATE, steps and
// action success (summary.md's formats).
std::string sweepMarkdown(const std::vector<SweepPoint>& points,
                          const std::vector<Summary>& summaries);

// Runs every combination of `axes` over `base` (its --set overrides first, then the point's),
// each into base.out/<name> as cow eval would (base.resume resumes each), checking every
// combination's config before the first runs. Stops at the first interrupted run and returns
// its signal (0 when all ran to the end). Alone only: no peers.
int runSweep(const EvaluationOptions& base, const std::vector<SweepAxis>& axes,
             const EvaluationHooks& hooks);

}  // namespace cow
