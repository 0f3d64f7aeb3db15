// The one loop every driver runs (cow eval, cow explore-bench, bench_eval, and later the Python
// binding and the MPI ranks): free slots take the next episodes (continuous batching), the
// world ticks, and the episodes that ended are measured and their slots freed. A driver calls
// tick() until done() and watches through an observer; it never writes a fill/tick/finish
// loop of its own.
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <optional>
#include <span>
#include <string>
#include <unordered_map>
#include <vector>

#include "engine/episode_stream.hpp"
#include "run/world.hpp"
#include "scenes/episodes.hpp"
#include "systems/metrics.hpp"

namespace cow {

// One episode to run: its stable id (which keys its random streams and its result line) and
// what the world starts it from. The episode and its goals belong to the caller and must
// outlive the evaluator.
struct EpisodeToRun {
  int64_t id = 0;
  const ObjectNavEpisode* episode = nullptr;
  std::span<const ObjectGoal> goals;
};

// Every episode of a dataset, its position in the file as its id (stable for --resume), with
// the goals its scene and category name (readObjectNavDataset checked that they exist).
std::vector<EpisodeToRun> datasetEpisodes(const ObjectNavDataset& dataset);

// What a driver sees of the loop; every hook may be left empty.
struct EvaluatorObserver {
  // Right after the world started an episode in `slot`.
  std::function<void(int32_t slot)> started;
  // After each simulation half (the chosen actions executed, the new frames rendered), while the
  // slots whose episode just ended still hold its last state.
  std::function<void()> simulated;
  // After an episode ended and was measured; its slot is free again.
  std::function<void(int32_t slot, const EpisodeResult& result)> finished;
  // After each whole tick: every active slot's columns describe one instant (its frame, pose
  // estimate, map and the action it chose next).
  std::function<void()> ticked;
};

// The endless source of a training environment: the next episode for the free `slot`, asked
// once per episode the slot starts, in ascending slot order within a tick.
using EpisodeSampler = std::function<EpisodeToRun(int32_t slot)>;

// A source that runs dry (the episodes another process hands out): the next episode for the
// free `slot`, asked as the sampler is, or nothing once none is left to start (it is not asked
// again then).
struct EpisodeFeed {
  std::function<std::optional<EpisodeToRun>(int32_t slot)> next;
  // Optional, asked once a tick after the slots are filled: the houses (scene ids) of the
  // episodes the feed holds and has not given yet, in the order it will give them. The
  // evaluator prepares the first the world lacks ahead, as it does for a dataset.
  std::function<std::vector<std::string>()> upcoming_scenes;
};

class Evaluator {
 public:
  // `done_ids`: episodes an earlier run finished (--resume), never started again.
  Evaluator(NavigationWorld& world, std::vector<EpisodeToRun> episodes,
            std::span<const int64_t> done_ids = {}, EvaluatorObserver observer = {});
  // Endless: every free slot takes `sampler`'s next episode at the start of each tick, so a slot
  // whose episode ended in one tick starts the next in the following one (never done()).
  Evaluator(NavigationWorld& world, EpisodeSampler sampler, EvaluatorObserver observer = {});
  // Fed: done() once the feed ran dry and every episode it gave has finished.
  Evaluator(NavigationWorld& world, EpisodeFeed feed, EvaluatorObserver observer = {});

  // Nothing running and nothing left to start.
  bool done() const;
  // One tick: start episodes in the free slots, simulate (execute the chosen actions), finish
  // the episodes that ended, let the agents decide. Returns the actions executed (a new
  // episode's first tick executes none: it renders its first frame and chooses).
  int64_t tick();
  // tick() until done().
  void run();
  // Drops every running episode unmeasured (an endless evaluator's reset); the next tick starts
  // new ones in every slot.
  void abandonRunning();

  // Episodes this evaluator runs (those done before excluded; a fed one counts those it was given
  // so far), and finished so far.
  int64_t total() const { return feed_.next ? fed_ : stream_.total(); }
  int64_t finished() const { return feed_.next ? fed_finished_ : stream_.finishedCount(); }
  // Steps taken so far, over every episode.
  int64_t steps() const { return steps_; }
  const EpisodeStream& stream() const { return stream_; }

 private:
  // Asks the world to prepare the first house the upcoming episodes need that it lacks: the
  // stream's next batch's worth, or the feed's upcoming_scenes.
  void prepareNextHouse();

  NavigationWorld& world_;
  std::vector<EpisodeToRun> episodes_;
  std::unordered_map<int64_t, size_t> index_of_;  // episode id -> index in episodes_
  EpisodeStream stream_;
  EpisodeSampler sampler_;
  EpisodeFeed feed_;
  bool feed_dry_ = false;
  int64_t fed_ = 0, fed_finished_ = 0;
  EvaluatorObserver observer_;
  int64_t steps_ = 0;
};

}  // namespace cow
