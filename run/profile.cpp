#include "run/profile.hpp"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <memory>
#include <set>

#include <nlohmann/json.hpp>

#include "engine/error.hpp"

namespace cow {

int64_t residentBytes() {
  std::ifstream statm("/proc/self/statm");
  int64_t size_pages = 0, resident_pages = 0;
  if (!(statm >> size_pages >> resident_pages)) return 0;
  return resident_pages * static_cast<int64_t>(::sysconf(_SC_PAGESIZE));
}

double ThroughputSample::msPerHouse() const {
  const int64_t houses = houses_prepared + warmup_houses_prepared;
  return houses > 0 ? 1e3 * (house_prepare_s + warmup_house_prepare_s) / static_cast<double>(houses)
                    : 0.0;
}

double ThroughputSample::outsideStepsSeconds() const {
  int64_t in_steps = 0;
  for (const StepTiming& t : timings) in_steps += t.total_ns;
  return std::max(0.0, seconds - static_cast<double>(in_steps) * 1e-9);
}

ThroughputSample measureThroughput(NavigationWorld& world, Evaluator& evaluator, int32_t threads,
                                   const ThroughputOptions& options) {
  ThroughputSample sample;
  sample.batch = world.capacity();
  sample.threads = threads;
  // The trace covers the first ticks, warm-up included (where the first houses load).
  int64_t traced = 0;
  const bool tracing = options.trace != nullptr && options.trace_ticks > 0;
  if (tracing) options.trace->start();
  const auto ticked = [&] {
    if (tracing && ++traced == options.trace_ticks) options.trace->stop();
  };
  const NavigationWorld::HousePreparation start = world.housePreparation();
  for (int64_t i = 0; i < options.warmup_ticks && !evaluator.done(); ++i) {
    evaluator.tick();
    ticked();
  }
  world.resetTimings();
  const NavigationWorld::HousePreparation before = world.housePreparation();
  sample.warmup_houses_prepared = before.houses - start.houses;
  sample.warmup_house_prepare_s = before.build_seconds - start.build_seconds;
  const int64_t finished_before = evaluator.finished();
  const int64_t t0 = traceClockNs();
  const auto elapsed = [&] { return static_cast<double>(traceClockNs() - t0) * 1e-9; };
  while ((elapsed() < options.seconds || sample.ticks < options.min_ticks) && !evaluator.done()) {
    sample.steps += evaluator.tick();
    ++sample.ticks;
    ticked();
  }
  if (tracing && traced < options.trace_ticks) options.trace->stop();
  sample.seconds = elapsed();
  sample.episodes = evaluator.finished() - finished_before;
  sample.timings = world.timings();
  sample.bytes_per_slot = world.table().bytesPerSlot();
  for (const std::string& name : world.table().columnNames()) {
    const ColumnInfo& info = world.table().info(name);
    sample.column_bytes.emplace_back(
        name, info.elements_per_slot * static_cast<int64_t>(info.element_size));
  }
  std::sort(sample.column_bytes.begin(), sample.column_bytes.end(),
            [](const auto& a, const auto& b) {
              return a.second != b.second ? a.second > b.second : a.first < b.first;
            });
  sample.resident_bytes = residentBytes();
  sample.houses_prepared = world.housePreparation().houses - before.houses;
  sample.house_prepare_s = world.housePreparation().build_seconds - before.build_seconds;
  sample.house_wait_s = world.housePreparation().seconds - before.seconds;
  sample.loaded_houses = world.loadedHouses();
  sample.loaded_house_bytes = world.loadedHouseBytes();
  return sample;
}

std::vector<EpisodeToRun> cycledEpisodes(const std::vector<EpisodeToRun>& episodes, int64_t count) {
  COW_ASSERT(!episodes.empty());
  const int64_t n = static_cast<int64_t>(episodes.size());
  std::vector<EpisodeToRun> cycled;
  cycled.reserve(static_cast<size_t>(count));
  for (int64_t k = 0; k < count; ++k) {
    EpisodeToRun e = episodes[static_cast<size_t>(k % n)];
    e.id += (k / n) * n;
    cycled.push_back(e);
  }
  return cycled;
}

nlohmann::json throughputToJson(const ThroughputSample& s) {
  const nlohmann::json steps =
      timingsToJson(s.timings, static_cast<int64_t>(std::llround(s.seconds * 1e9)));
  nlohmann::json columns = nlohmann::json::array();
  for (const auto& [name, bytes] : s.column_bytes)
    columns.push_back({{"name", name}, {"bytes_per_slot", bytes}});
  return {{"batch", s.batch},
          {"threads", s.threads},
          {"ticks", s.ticks},
          {"steps", s.steps},
          {"episodes", s.episodes},
          {"seconds", s.seconds},
          {"steps_per_s", s.stepsPerSecond()},
          {"bytes_per_slot", s.bytes_per_slot},
          {"resident_bytes", s.resident_bytes},
          {"houses_prepared", s.houses_prepared},
          {"house_prepare_s", s.house_prepare_s},
          {"house_wait_s", s.house_wait_s},
          {"house_wait_share", s.seconds > 0 ? s.house_wait_s / s.seconds : 0.0},
          {"warmup_houses_prepared", s.warmup_houses_prepared},
          {"warmup_house_prepare_s", s.warmup_house_prepare_s},
          {"ms_per_house", s.msPerHouse()},
          {"columns", columns},
          {"loaded_houses", s.loaded_houses},
          {"loaded_house_bytes", s.loaded_house_bytes},
          {"outside_steps_share", s.seconds > 0 ? s.outsideStepsSeconds() / s.seconds : 0.0},
          {"systems", steps}};
}

std::string formatThroughputTable(const std::vector<ThroughputSample>& samples) {
  // The step columns: every step any sample ran, in the order they first appear.
  std::vector<std::string> names;
  for (const ThroughputSample& s : samples)
    for (const StepTiming& t : s.timings)
      if (std::find(names.begin(), names.end(), t.name) == names.end()) names.push_back(t.name);
  std::string out;
  char cell[64];
  const auto add = [&](const char* format, auto... values) {
    std::snprintf(cell, sizeof cell, format, values...);
    out += cell;
  };
  add("%7s %5s %9s %9s %6s %9s %7s", "threads", "batch", "steps/s", "MB/slot", "houses", "ms/house",
      "wait%");
  for (const std::string& n : names)
    add(" %*s", std::max<int>(6, static_cast<int>(n.size())), n.c_str());
  add(" %7s\n", "other%");
  for (const ThroughputSample& s : samples) {
    add("%7d %5d %9.1f %9.3f %6lld %9.1f %6.1f%%", s.threads, s.batch, s.stepsPerSecond(),
        static_cast<double>(s.bytes_per_slot) / 1e6, static_cast<long long>(s.houses_prepared),
        s.msPerHouse(), s.seconds > 0 ? 100.0 * s.house_wait_s / s.seconds : 0.0);
    for (const std::string& n : names) {
      const auto t = std::find_if(s.timings.begin(), s.timings.end(),
                                  [&](const StepTiming& x) { return x.name == n; });
      const int width = std::max<int>(6, static_cast<int>(n.size()));
      if (t == s.timings.end() || s.seconds <= 0) {
        add(" %*s", width, "-");
      } else {
        add(" %*.1f%%", width - 1, 100.0 * static_cast<double>(t->total_ns) * 1e-9 / s.seconds);
      }
    }
    add(" %6.1f%%\n", s.seconds > 0 ? 100.0 * s.outsideStepsSeconds() / s.seconds : 0.0);
  }
  return out;
}

}  // namespace cow
