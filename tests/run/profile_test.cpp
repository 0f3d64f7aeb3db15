// The throughput measurement cow profile and bench/ share: what it counts matches the run it
// measured, house preparation is timed where it happens, a traced run gives the same results as
// an untraced one, and the cycling source restarts the dataset with fresh ids.
#include "run/profile.hpp"

#include <gtest/gtest.h>

#include <map>
#include <set>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "engine/threads.hpp"
#include "io/episodes.hpp"
#include "systems/localize/oracle.hpp"
#include "tests/run/apartment.hpp"

namespace cow {
namespace {

constexpr int32_t kEpisodes = 10;

struct ApartmentRun {
  Config config;
  OracleLocalizer oracle;
  int64_t loads = 0;
  std::unique_ptr<NavigationWorld> world;
  ObjectNavDataset dataset;

  explicit ApartmentRun(int32_t batch) {
    const testing::Apartment& a = testing::apartment(kEpisodes);
    config = presetConfig("robothor-like");
    config.batch_size = batch;
    config.max_steps = 60;
    dataset = a.dataset();
    world = std::make_unique<NavigationWorld>(
        navigationSetupFor(config),
        [this, &a](const std::string&) {
          ++loads;
          return a.scene;
        },
        oracle, config.categories);
  }
};

TEST(Throughput, CountsWhatTheRunDid) {
  ApartmentRun run(4);
  int64_t ticks = 0;
  EvaluatorObserver observer;
  observer.ticked = [&] { ++ticks; };
  Evaluator evaluator(*run.world, datasetEpisodes(run.dataset), {}, observer);
  ThroughputOptions options;
  options.seconds = 0;
  options.min_ticks = 25;
  options.warmup_ticks = 2;
  const ThroughputSample s = measureThroughput(*run.world, evaluator, 3, options);
  EXPECT_EQ(s.batch, 4);
  EXPECT_EQ(s.threads, 3);  // as given
  EXPECT_EQ(s.ticks, 25);
  EXPECT_EQ(ticks, 27);  // warm-up included in the run, not in the figures
  // The second warm-up tick executed at most one action a slot (the first none).
  EXPECT_LE(s.steps, evaluator.steps());
  EXPECT_GE(s.steps, evaluator.steps() - 4);
  EXPECT_GT(s.steps, 0);
  EXPECT_LE(s.steps, 4 * 25);
  EXPECT_LE(s.episodes, evaluator.finished());
  // The one house loaded in the warm-up: counted there, with its time, and never again.
  EXPECT_EQ(run.loads, 1);
  EXPECT_EQ(s.warmup_houses_prepared, 1);
  EXPECT_GT(s.warmup_house_prepare_s, 0);
  EXPECT_EQ(s.houses_prepared, 0);
  EXPECT_EQ(s.house_prepare_s, 0);
  EXPECT_EQ(s.house_wait_s, 0);
  EXPECT_NEAR(s.msPerHouse(), 1e3 * s.warmup_house_prepare_s, 1e-9);
  EXPECT_EQ(s.loaded_houses, 1);
  EXPECT_GT(s.loaded_house_bytes, 0);
  EXPECT_EQ(s.bytes_per_slot, run.world->table().bytesPerSlot());
  int64_t column_sum = 0;
  for (size_t i = 0; i < s.column_bytes.size(); ++i) {
    column_sum += s.column_bytes[i].second;
    if (i > 0) {
      EXPECT_GE(s.column_bytes[i - 1].second, s.column_bytes[i].second);
    }
  }
  EXPECT_EQ(column_sum, s.bytes_per_slot);
  EXPECT_EQ(s.column_bytes.size(), run.world->table().columnNames().size());
  EXPECT_GT(s.resident_bytes, 0);
  // Every step of the tick, each called once a measured tick; their time fits the wall time.
  std::vector<std::string> names;
  int64_t step_ns = 0;
  for (const StepTiming& t : s.timings) {
    names.push_back(t.name);
    EXPECT_EQ(t.calls, 25) << t.name;
    step_ns += t.total_ns;
  }
  EXPECT_EQ(names, (std::vector<std::string>{"act", "metrics", "render", "failure_check",
                                             "odometry", "localize", "mapping", "policy"}));
  EXPECT_LE(static_cast<double>(step_ns) * 1e-9, s.seconds);
  EXPECT_NEAR(s.outsideStepsSeconds(), s.seconds - static_cast<double>(step_ns) * 1e-9, 1e-9);

  const nlohmann::json j = throughputToJson(s);
  EXPECT_EQ(j["steps"], s.steps);
  EXPECT_NEAR(j["steps_per_s"].get<double>(), static_cast<double>(s.steps) / s.seconds, 1e-6);
  ASSERT_EQ(j["systems"].size(), names.size());
  double shares = j["outside_steps_share"].get<double>();
  for (const nlohmann::json& system : j["systems"]) shares += system["share"].get<double>();
  EXPECT_NEAR(shares, 1.0, 1e-9) << "the shares split the wall time";
  const std::string table = formatThroughputTable({s});
  for (const std::string& n : names) EXPECT_NE(table.find(n), std::string::npos) << table;
  EXPECT_NE(table.find("steps/s"), std::string::npos);
}

TEST(Throughput, HouseLoadsDuringTheMeasurementAreCountedThere) {
  ApartmentRun run(2);
  Evaluator evaluator(*run.world, datasetEpisodes(run.dataset));
  ThroughputOptions options;
  options.seconds = 0;
  options.min_ticks = 1;
  const ThroughputSample s = measureThroughput(*run.world, evaluator, 1, options);
  EXPECT_EQ(s.warmup_houses_prepared, 0);
  EXPECT_EQ(s.houses_prepared, 1);
  EXPECT_GT(s.house_prepare_s, 0);
  // Nothing prepared it ahead (the first tick needs it): the slots waited as long as it took.
  EXPECT_NEAR(s.house_wait_s, s.house_prepare_s, 0.01 * s.house_prepare_s + 1e-3);
  EXPECT_LE(s.house_wait_s, s.seconds);
  EXPECT_GT(s.outsideStepsSeconds(), s.house_wait_s * 0.99);
}

// Every result line of the dataset run to its end at `batch`, traced or not.
std::map<int64_t, std::string> resultsOf(int32_t batch, bool traced) {
  ApartmentRun run(batch);
  std::map<int64_t, std::string> lines;
  EvaluatorObserver observer;
  observer.finished = [&](int32_t, const EpisodeResult& r) { lines[r.index] = toJsonLine(r); };
  Evaluator evaluator(*run.world, datasetEpisodes(run.dataset), {}, observer);
  TraceRecorder trace;
  ThroughputOptions options;
  options.seconds = 0;
  options.min_ticks = 1 << 30;  // to the end
  if (traced) {
    options.trace = &trace;
    options.trace_ticks = 1 << 30;
  }
  const ThroughputSample s = measureThroughput(*run.world, evaluator, 2, options);
  EXPECT_TRUE(evaluator.done());
  EXPECT_EQ(s.episodes, kEpisodes);
  EXPECT_EQ(traced, !trace.spans().empty());
  EXPECT_EQ(TraceRecorder::active(), nullptr);
  return lines;
}

TEST(Throughput, ATracedRunGivesTheSameResults) {
  const ThreadLimit limit(2);
  const std::map<int64_t, std::string> plain = resultsOf(3, false);
  ASSERT_EQ(plain.size(), static_cast<size_t>(kEpisodes));
  EXPECT_EQ(resultsOf(3, true), plain);
}

TEST(Throughput, CycledEpisodesRestartTheDatasetWithNewIds) {
  const testing::Apartment& a = testing::apartment(kEpisodes);
  const ObjectNavDataset dataset = a.dataset();
  const std::vector<EpisodeToRun> episodes = datasetEpisodes(dataset);
  const std::vector<EpisodeToRun> cycled = cycledEpisodes(episodes, 3 * kEpisodes + 2);
  ASSERT_EQ(cycled.size(), static_cast<size_t>(3 * kEpisodes + 2));
  std::set<int64_t> ids;
  for (int32_t k = 0; k < static_cast<int32_t>(cycled.size()); ++k) {
    EXPECT_EQ(cycled[static_cast<size_t>(k)].episode,
              episodes[static_cast<size_t>(k % kEpisodes)].episode);
    EXPECT_EQ(cycled[static_cast<size_t>(k)].id, k);
    ids.insert(cycled[static_cast<size_t>(k)].id);
  }
  EXPECT_EQ(ids.size(), cycled.size());
}

}  // namespace
}  // namespace cow
