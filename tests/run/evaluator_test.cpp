// The Evaluator, the one fill -> tick -> finish loop: every episode runs once, results do not
// depend on the batch, episodes done before are skipped, and the observer sees each stage.
#include "run/evaluator.hpp"

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <algorithm>
#include <deque>
#include <functional>
#include <map>
#include <mutex>
#include <optional>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "components/episode.hpp"
#include "components/observation.hpp"
#include "engine/error.hpp"
#include "engine/trace.hpp"
#include "io/episodes.hpp"
#include "run/houses.hpp"
#include "systems/localize/oracle.hpp"
#include "tests/run/apartment.hpp"

namespace cow {
namespace {

constexpr int32_t kEpisodes = 10;

const testing::Apartment& apartment() { return testing::apartment(kEpisodes); }

struct RunRecord {
  std::map<int64_t, std::string> lines;  // episode id -> result line
  int64_t started = 0, ticks = 0, finished = 0, steps = 0, house_loads = 0;
  int64_t ended_seen_in_simulated = 0;  // slots ended when `simulated` ran, over ticks
  int64_t ended_seen_in_ticked = 0;     // the same when `ticked` ran: none, they are finished
  int64_t steps_of_results = 0;
  bool has_rgb = false;  // the world's table has kRgb
  int64_t bytes_per_slot = 0;
};

// `tune` changes the config (noise, odometry); `threads` 0: every hardware thread;
// `rgb_readers` as NavigationSetup's.
RunRecord evaluate(int32_t batch, std::vector<int64_t> done_ids = {},
                   const std::function<void(Config&)>& tune = {}, int32_t threads = 0,
                   RgbReaders rgb_readers = RgbReaders::kEverySlot) {
  std::optional<tbb::global_control> limit;
  if (threads > 0)
    limit.emplace(tbb::global_control::max_allowed_parallelism, static_cast<size_t>(threads));
  const testing::Apartment& a = apartment();
  Config config = presetConfig("robothor-like");
  config.batch_size = batch;
  config.max_steps = 60;
  if (tune) tune(config);
  RunRecord run;
  const HouseLoader loader = [&](const std::string&) {
    ++run.house_loads;
    return a.scene;
  };
  OracleLocalizer oracle;
  NavigationSetup setup = navigationSetupFor(config);
  setup.rgb_readers = rgb_readers;
  NavigationWorld world(setup, loader, oracle, config.categories);
  run.has_rgb = world.table().has(kRgb.name);
  run.bytes_per_slot = world.table().bytesPerSlot();
  const ObjectNavDataset dataset = a.dataset();
  EvaluatorObserver observer;
  observer.started = [&](int32_t slot) {
    ++run.started;
    EXPECT_EQ(world.table().get(kActive)[slot], 1);
  };
  observer.simulated = [&] {
    for (int32_t slot = 0; slot < world.capacity(); ++slot)
      run.ended_seen_in_simulated += world.ended(slot);
  };
  observer.ticked = [&] {
    ++run.ticks;
    for (int32_t slot = 0; slot < world.capacity(); ++slot)
      run.ended_seen_in_ticked += world.ended(slot);
  };
  observer.finished = [&](int32_t slot, const EpisodeResult& result) {
    ++run.finished;
    EXPECT_EQ(world.table().get(kActive)[slot], 0) << "the slot is free again";
    EXPECT_TRUE(run.lines.emplace(result.index, toJsonLine(result)).second)
        << "episode " << result.index << " finished twice";
    run.steps_of_results += result.steps;
  };
  Evaluator evaluator(world, datasetEpisodes(dataset), done_ids, observer);
  EXPECT_EQ(evaluator.total(), kEpisodes - static_cast<int64_t>(done_ids.size()));
  while (!evaluator.done()) {
    const int64_t stepped = evaluator.tick();
    EXPECT_GE(stepped, 0);
    EXPECT_LE(stepped, batch);
  }
  run.steps = evaluator.steps();
  EXPECT_EQ(evaluator.finished(), evaluator.total());
  return run;
}

TEST(Evaluator, RunsEveryEpisodeOnceWithTheSameResultsWhateverTheBatch) {
  ASSERT_EQ(apartment().sampled.episodes.size(), static_cast<size_t>(kEpisodes));
  const RunRecord one = evaluate(1);
  ASSERT_EQ(one.lines.size(), static_cast<size_t>(kEpisodes));
  EXPECT_EQ(one.started, kEpisodes);
  EXPECT_EQ(one.finished, kEpisodes);
  EXPECT_EQ(one.house_loads, 1) << "one house, loaded once";
  // Every step of every episode is counted once, and each ended slot is seen after the
  // simulation half, before it is freed; after the tick it is gone.
  EXPECT_EQ(one.steps, one.steps_of_results);
  EXPECT_EQ(one.ended_seen_in_simulated, kEpisodes);
  EXPECT_EQ(one.ended_seen_in_ticked, 0);
  // Batch 1: one action a tick, and a first tick per episode that renders and chooses only.
  EXPECT_EQ(one.ticks, one.steps + kEpisodes);
  for (const int32_t batch : {4, 16}) {
    const RunRecord batched = evaluate(batch);
    EXPECT_EQ(batched.lines, one.lines) << "batch " << batch;
    EXPECT_EQ(batched.steps, one.steps);
    EXPECT_LT(batched.ticks, one.ticks) << "batch " << batch << " steps episodes together";
  }
}

// Noise everywhere (RGB, depth, twice the actuation noise) and drift-corrected mapping: still
// the same lines for one slot on one thread as for a batch on two.
TEST(Evaluator, NoisyRunsWithSlamGiveTheSameResultsWhateverTheBatchAndThreads) {
  const auto noisy = [](Config& c) {
    c.actuation_noise_scale = 2;
    c.sensor_noise.rgb = c.sensor_noise.depth = true;
    c.odometry = OdometryMode::kSlam;
  };
  const RunRecord one = evaluate(1, {}, noisy, 1);
  ASSERT_EQ(one.lines.size(), static_cast<size_t>(kEpisodes));
  const RunRecord batched = evaluate(4, {}, noisy, 2);
  EXPECT_EQ(batched.lines, one.lines);
  EXPECT_NE(one.lines, evaluate(4).lines) << "the noise and slam change the episodes";
}

// Nothing reads colour (the oracle, no videos): no kRgb column and no shading, with RGB noise
// on, and the same results as a run that renders it.
TEST(Evaluator, ARunThatNeedsNoColourRendersNoneWithTheSameResults) {
  const auto noisy = [](Config& c) { c.sensor_noise.rgb = c.sensor_noise.depth = true; };
  const RunRecord coloured = evaluate(4, {}, noisy, 2, RgbReaders::kEverySlot);
  const RunRecord plain = evaluate(4, {}, noisy, 2, RgbReaders::kNone);
  EXPECT_TRUE(coloured.has_rgb);
  EXPECT_FALSE(plain.has_rgb);
  const Camera camera = navigationSetupFor(presetConfig("robothor-like")).camera;
  EXPECT_EQ(coloured.bytes_per_slot - plain.bytes_per_slot,
            3 * camera.width * camera.height + 4);  // kRgb, kRgbWanted
  ASSERT_EQ(plain.lines.size(), static_cast<size_t>(kEpisodes));
  EXPECT_EQ(plain.lines, coloured.lines);
}

TEST(Evaluator, SkipsTheEpisodesDoneBefore) {
  const RunRecord whole = evaluate(4);
  const RunRecord rest = evaluate(4, {0, 3, 9});
  EXPECT_EQ(rest.started, kEpisodes - 3);
  std::map<int64_t, std::string> expected = whole.lines;
  for (const int64_t done : {0, 3, 9}) expected.erase(done);
  EXPECT_EQ(rest.lines, expected);
}

// Fed in chunks, out of order, as an MPI rank is (ids handed out by rank 0): the same lines as the
// whole dataset in one stream, each episode once, and done only when the feed ran dry and the
// last episode it gave has finished.
TEST(Evaluator, AFedEvaluatorRunsWhatItIsGivenWithTheSameResults) {
  const RunRecord whole = evaluate(4);
  const testing::Apartment& a = apartment();
  Config config = presetConfig("robothor-like");
  config.batch_size = 3;
  config.max_steps = 60;
  OracleLocalizer oracle;
  NavigationWorld world(
      navigationSetupFor(config), [&](const std::string&) { return a.scene; }, oracle,
      config.categories);
  const ObjectNavDataset dataset = a.dataset();
  const std::vector<EpisodeToRun> episodes = datasetEpisodes(dataset);
  // Chunks of 4, 1 and 3 ids: 9 of the 10 episodes, 6 left out.
  std::vector<std::vector<int64_t>> chunks = {{9, 2, 7, 0}, {5}, {1, 3, 8}, {4}};
  std::vector<int64_t> queue;
  int64_t asked_dry = 0;
  EpisodeFeed feed;
  feed.next = [&](int32_t slot) -> std::optional<EpisodeToRun> {
    EXPECT_EQ(world.table().get(kActive)[slot], 0) << "asked for a free slot only";
    if (queue.empty() && !chunks.empty()) {
      queue = chunks.front();
      chunks.erase(chunks.begin());
    }
    if (queue.empty()) {
      ++asked_dry;
      return std::nullopt;
    }
    const int64_t id = queue.front();
    queue.erase(queue.begin());
    return episodes[static_cast<size_t>(id)];
  };
  std::map<int64_t, std::string> lines;
  EvaluatorObserver observer;
  observer.finished = [&](int32_t, const EpisodeResult& r) {
    EXPECT_TRUE(lines.emplace(r.index, toJsonLine(r)).second) << r.index << " finished twice";
  };
  Evaluator evaluator(world, std::move(feed), observer);
  EXPECT_FALSE(evaluator.done()) << "not before the feed is asked";
  int64_t ticks = 0;
  while (!evaluator.done()) {
    evaluator.tick();
    ASSERT_LT(++ticks, 10000);
  }
  EXPECT_EQ(asked_dry, 1) << "a dry feed is asked once";
  EXPECT_EQ(evaluator.total(), 9);
  EXPECT_EQ(evaluator.finished(), 9);
  std::map<int64_t, std::string> expected = whole.lines;
  expected.erase(6);
  EXPECT_EQ(lines, expected);
}

// A start outside the house (once evaluated as a normal episode) or far above its floor is
// recorded as failed with its reason before any step, never simulated, left out of the means,
// and the other episodes run as before.
TEST(Evaluator, AStartOutsideTheHouseOrOffItsFloorIsRecordedAsInvalid) {
  const testing::Apartment& a = apartment();
  Config config = presetConfig("robothor-like");
  config.batch_size = 4;
  config.max_steps = 60;
  const RunRecord whole = evaluate(4);
  ObjectNavDataset dataset = a.dataset();
  dataset.episodes[2].start_position.x += 1000.0f;  // 1 km away
  dataset.episodes[5].start_position.y += 2.0f;     // in the house, 2 m above the floor
  OracleLocalizer oracle;
  NavigationWorld world(
      navigationSetupFor(config), [&](const std::string&) { return a.scene; }, oracle,
      config.categories);
  std::map<int64_t, EpisodeResult> results;
  EvaluatorObserver observer;
  observer.finished = [&](int32_t, const EpisodeResult& r) { results[r.index] = r; };
  Evaluator(world, datasetEpisodes(dataset), {}, observer).run();
  ASSERT_EQ(results.size(), static_cast<size_t>(kEpisodes));
  for (const int64_t id : {2, 5}) {
    const EpisodeResult& r = results.at(id);
    EXPECT_EQ(r.failure_reason, FailureReason::kInvalidStart) << id;
    EXPECT_TRUE(r.unreachable()) << "left out of the means";
    EXPECT_EQ(r.steps, 0);
    EXPECT_EQ(r.path_length, 0.0f);
    EXPECT_FALSE(r.success_cow || r.success_habitat);
    EXPECT_NE(toJsonLine(r).find("\"failure_reason\":\"invalid_start\""), std::string::npos);
    EXPECT_EQ(parseJsonLine(toJsonLine(r), "x"), r);
  }
  for (const auto& [id, r] : results) {
    if (id == 2 || id == 5) continue;
    EXPECT_EQ(toJsonLine(r), whole.lines.at(id)) << id;
  }
}

// The apartment's episodes twice, the second time in a house named "b" (the same scene): the
// stream reaches b's episodes while a's still run.
ObjectNavDataset twoHouses(const testing::Apartment& a) {
  ObjectNavDataset dataset = a.dataset();
  const size_t n = dataset.episodes.size();
  for (size_t i = 0; i < n; ++i) {
    ObjectNavEpisode e = dataset.episodes[i];
    e.episode_id.push_back('b');
    e.scene_id.assign(1, 'b');
    dataset.episodes.push_back(e);
  }
  std::map<std::string, std::vector<ObjectGoal>> goals = dataset.goals_by_category;
  for (const auto& [key, instances] : goals) {
    for (const ObjectNavEpisode& e : a.dataset().episodes)
      if (key == goalsKey(e.scene_id, e.object_category))
        dataset.goals_by_category[goalsKey("b", e.object_category)] = instances;
  }
  return dataset;
}

// Four slots, so that the stream looks four episodes ahead; short episodes.
Config twoHousesConfig() {
  Config config = presetConfig("robothor-like");
  config.batch_size = 4;
  config.max_steps = 60;
  return config;
}

TEST(Evaluator, PreparesTheNextHouseAheadWithTheSameResults) {
  const testing::Apartment& a = apartment();
  const ObjectNavDataset dataset = twoHouses(a);
  Config config = twoHousesConfig();
  const std::thread::id main_thread = std::this_thread::get_id();
  std::mutex mutex;
  std::map<std::string, std::thread::id> loaded_on;
  const HouseLoader loader = [&](const std::string& scene_id) {
    const std::lock_guard<std::mutex> hold(mutex);
    EXPECT_TRUE(loaded_on.emplace(scene_id, std::this_thread::get_id()).second) << scene_id;
    return a.scene;
  };
  OracleLocalizer oracle;
  NavigationWorld world(navigationSetupFor(config), loader, oracle, config.categories);
  std::map<int64_t, std::string> lines;
  EvaluatorObserver observer;
  observer.finished = [&](int32_t, const EpisodeResult& r) { lines[r.index] = toJsonLine(r); };
  TraceRecorder trace;
  trace.start();
  Evaluator(world, datasetEpisodes(dataset), {}, observer).run();
  trace.stop();
  ASSERT_EQ(lines.size(), dataset.episodes.size());
  // On the trace, the two loads on their own tracks, each track's spans nested or apart.
  std::map<std::string, std::set<int32_t>> tracks_of;
  std::map<int32_t, std::vector<const TraceRecorder::Span*>> by_track;
  for (const TraceRecorder::Span& span : trace.spans()) {
    tracks_of[span.name].insert(span.track);
    by_track[span.track].push_back(&span);
  }
  EXPECT_EQ(tracks_of["load apartment"], std::set<int32_t>{TraceRecorder::kHouseTrack});
  EXPECT_EQ(tracks_of["load b"], std::set<int32_t>{TraceRecorder::kHouseAheadTrack});
  EXPECT_EQ(tracks_of["navmesh"],
            (std::set<int32_t>{TraceRecorder::kNavmeshTrack, TraceRecorder::kNavmeshAheadTrack}));
  for (const auto& [track, spans] : by_track)
    for (const TraceRecorder::Span* x : spans)
      for (const TraceRecorder::Span* y : spans) {
        const bool apart = x->end_ns <= y->start_ns || y->end_ns <= x->start_ns;
        const bool nested = (x->start_ns <= y->start_ns && y->end_ns <= x->end_ns) ||
                            (y->start_ns <= x->start_ns && x->end_ns <= y->end_ns);
        EXPECT_TRUE(apart || nested) << track << ": " << x->name << ", " << y->name;
      }
  // The first house is loaded when the first tick needs it; the second ahead, elsewhere.
  ASSERT_EQ(loaded_on.size(), 2u);
  EXPECT_EQ(loaded_on.at("apartment"), main_thread);
  EXPECT_NE(loaded_on.at("b"), main_thread);
  EXPECT_EQ(world.housePreparation().houses, 2);
  EXPECT_GT(world.housePreparation().build_seconds, 0);

  // The same episodes at batch 1 never look ahead past the running one's house: the results are
  // the same.
  config.batch_size = 1;
  NavigationWorld alone(
      navigationSetupFor(config), [&](const std::string&) { return a.scene; }, oracle,
      config.categories);
  std::map<int64_t, std::string> alone_lines;
  EvaluatorObserver alone_observer;
  alone_observer.finished = [&](int32_t, const EpisodeResult& r) {
    alone_lines[r.index] = toJsonLine(r);
  };
  Evaluator(alone, datasetEpisodes(dataset), {}, alone_observer).run();
  EXPECT_EQ(alone_lines, lines);
}

// A feed that says which houses its held episodes need (an MPI rank, which takes its next
// chunk once every id it holds has started): the second house is prepared ahead, off the
// ticking thread, with the same results as the dataset run in one stream.
TEST(Evaluator, AFedEvaluatorPreparesTheHouseOfItsNextChunkAhead) {
  const testing::Apartment& a = apartment();
  const ObjectNavDataset dataset = twoHouses(a);
  const std::vector<EpisodeToRun> episodes = datasetEpisodes(dataset);
  Config config = twoHousesConfig();
  const std::thread::id main_thread = std::this_thread::get_id();
  std::mutex mutex;
  std::map<std::string, std::thread::id> loaded_on;
  OracleLocalizer oracle;
  NavigationWorld world(
      navigationSetupFor(config),
      [&](const std::string& scene_id) {
        const std::lock_guard<std::mutex> hold(mutex);
        loaded_on.emplace(scene_id, std::this_thread::get_id());
        return a.scene;
      },
      oracle, config.categories);
  // Chunks of one house each, as rank 0 hands them out: the first house's ids, then b's.
  const int64_t n = static_cast<int64_t>(episodes.size()) / 2;
  std::vector<std::vector<int64_t>> chunks;
  for (const int64_t house_start : {int64_t{0}, n})
    for (int64_t start = house_start; start < house_start + n; start += 3) {
      chunks.push_back({});
      for (int64_t id = start; id < std::min(start + 3, house_start + n); ++id)
        chunks.back().push_back(id);
    }
  std::deque<int64_t> held;
  const auto refill = [&] {
    if (!held.empty() || chunks.empty()) return;
    held.assign(chunks.front().begin(), chunks.front().end());
    chunks.erase(chunks.begin());
  };
  EpisodeFeed feed;
  feed.next = [&](int32_t) -> std::optional<EpisodeToRun> {
    refill();
    if (held.empty()) return std::nullopt;
    const int64_t id = held.front();
    held.pop_front();
    return episodes[static_cast<size_t>(id)];
  };
  int64_t asked = 0;
  feed.upcoming_scenes = [&] {
    ++asked;
    refill();
    std::vector<std::string> scenes;
    for (const int64_t id : held)
      scenes.push_back(episodes[static_cast<size_t>(id)].episode->scene_id);
    return scenes;
  };
  std::map<int64_t, std::string> lines;
  EvaluatorObserver observer;
  observer.finished = [&](int32_t, const EpisodeResult& r) { lines[r.index] = toJsonLine(r); };
  Evaluator(world, std::move(feed), observer).run();
  EXPECT_GT(asked, 0);
  ASSERT_EQ(lines.size(), episodes.size());
  ASSERT_EQ(loaded_on.size(), 2u);
  EXPECT_EQ(loaded_on.at("apartment"), main_thread);
  EXPECT_NE(loaded_on.at("b"), main_thread) << "b was loaded when needed, not ahead";

  std::map<int64_t, std::string> streamed;
  NavigationWorld alone(
      navigationSetupFor(config), [&](const std::string&) { return a.scene; }, oracle,
      config.categories);
  EvaluatorObserver alone_observer;
  alone_observer.finished = [&](int32_t, const EpisodeResult& r) {
    streamed[r.index] = toJsonLine(r);
  };
  Evaluator(alone, episodes, {}, alone_observer).run();
  EXPECT_EQ(lines, streamed);
}

TEST(Evaluator, AHousePreparedAheadThatFailsFailsWhenItIsNeeded) {
  const testing::Apartment& a = apartment();
  const ObjectNavDataset dataset = twoHouses(a);
  Config config = twoHousesConfig();
  OracleLocalizer oracle;
  NavigationWorld world(
      navigationSetupFor(config),
      [&](const std::string& scene_id) {
        if (scene_id == "b") throw Error("houses/b.json", "malformed JSON");
        return a.scene;
      },
      oracle, config.categories);
  int64_t finished = 0;
  EvaluatorObserver observer;
  observer.finished = [&](int32_t, const EpisodeResult&) { ++finished; };
  Evaluator evaluator(world, datasetEpisodes(dataset), {}, observer);
  try {
    evaluator.run();
    FAIL() << "house b's error was lost";
  } catch (const Error& e) {
    EXPECT_EQ(std::string(e.what()), "houses/b.json: malformed JSON");
  }
  // Raised when b's first episode started, after some of the first house's had finished.
  EXPECT_GT(finished, 0);
  EXPECT_LT(finished, static_cast<int64_t>(dataset.episodes.size()));
}

}  // namespace
}  // namespace cow
