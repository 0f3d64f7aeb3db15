#include "run/evaluator.hpp"

#include <algorithm>
#include <optional>
#include <string>

#include "components/action.hpp"
#include "components/actuation.hpp"
#include "components/episode.hpp"
#include "components/metrics.hpp"
#include "engine/error.hpp"
#include "engine/trace.hpp"

namespace cow {
namespace {

std::vector<int64_t> idsOf(const std::vector<EpisodeToRun>& episodes) {
  std::vector<int64_t> ids;
  ids.reserve(episodes.size());
  for (const EpisodeToRun& e : episodes) ids.push_back(e.id);
  return ids;
}

}  // namespace

std::vector<EpisodeToRun> datasetEpisodes(const ObjectNavDataset& dataset) {
  std::vector<EpisodeToRun> episodes;
  episodes.reserve(dataset.episodes.size());
  for (size_t i = 0; i < dataset.episodes.size(); ++i) {
    const ObjectNavEpisode& e = dataset.episodes[i];
    const auto goals = dataset.goals_by_category.find(goalsKey(e.scene_id, e.object_category));
    COW_ASSERT(goals != dataset.goals_by_category.end());
    episodes.push_back({static_cast<int64_t>(i), &e, goals->second});
  }
  return episodes;
}

Evaluator::Evaluator(NavigationWorld& world, std::vector<EpisodeToRun> episodes,
                     std::span<const int64_t> done_ids, EvaluatorObserver observer)
    : world_(world),
      episodes_(std::move(episodes)),
      stream_(idsOf(episodes_), world.capacity(), done_ids),
      observer_(std::move(observer)) {
  for (size_t i = 0; i < episodes_.size(); ++i) index_of_[episodes_[i].id] = i;
}

Evaluator::Evaluator(NavigationWorld& world, EpisodeSampler sampler, EvaluatorObserver observer)
    : world_(world),
      stream_({}, world.capacity()),
      sampler_(std::move(sampler)),
      observer_(std::move(observer)) {
  COW_ASSERT(sampler_);
}

Evaluator::Evaluator(NavigationWorld& world, EpisodeFeed feed, EvaluatorObserver observer)
    : world_(world),
      stream_({}, world.capacity()),
      feed_(std::move(feed)),
      observer_(std::move(observer)) {
  COW_ASSERT(feed_.next);
}

bool Evaluator::done() const {
  if (sampler_) return false;
  if (!feed_.next) return stream_.done();
  if (!feed_dry_) return false;
  const std::span<const int32_t> active = world_.table().get(kActive);
  return std::none_of(active.begin(), active.end(), [](int32_t a) { return a != 0; });
}

int64_t Evaluator::tick() {
  // The phases of a tick on the trace (cow profile), around the pipeline's step spans.
  const TraceScope tick_span("tick");
  std::optional<TraceScope> phase(std::in_place, "start episodes");
  if (feed_.next) {
    const std::span<const int32_t> active = world_.table().get(kActive);
    for (int32_t slot = 0; slot < world_.capacity() && !feed_dry_; ++slot) {
      if (active[slot] != 0) continue;
      const std::optional<EpisodeToRun> e = feed_.next(slot);
      if (!e) {
        feed_dry_ = true;
        break;
      }
      ++fed_;
      world_.start(slot, e->id, *e->episode, e->goals);
      if (observer_.started) observer_.started(slot);
    }
    if (feed_.upcoming_scenes) prepareNextHouse();
  } else if (sampler_) {
    const std::span<const int32_t> active = world_.table().get(kActive);
    for (int32_t slot = 0; slot < world_.capacity(); ++slot) {
      if (active[slot] != 0) continue;
      const EpisodeToRun e = sampler_(slot);
      world_.start(slot, e.id, *e.episode, e.goals);
      if (observer_.started) observer_.started(slot);
    }
  } else {
    for (int32_t slot : stream_.fill()) {
      const EpisodeToRun& e = episodes_[index_of_.at(stream_.episodeIn(slot))];
      world_.start(slot, e.id, *e.episode, e.goals);
      if (observer_.started) observer_.started(slot);
    }
    prepareNextHouse();
  }
  // The slots whose chosen action this tick executes (a new episode has none yet).
  int64_t stepped = 0;
  const std::span<const int32_t> active = world_.table().get(kActive);
  const std::span<const int32_t> action = world_.table().get(kAction);
  for (int32_t slot = 0; slot < world_.capacity(); ++slot)
    stepped += active[slot] != 0 && action[slot] != kNoAction;
  phase.emplace("simulate");
  world_.simulate();
  if (observer_.simulated) observer_.simulated();
  phase.emplace("finish episodes");
  steps_ += stepped;
  const std::span<const int32_t> end = world_.table().get(kMetricEpisodeEnd);
  const auto finishEnded = [&](bool invalid_starts_only) {
    for (int32_t slot = 0; slot < world_.capacity(); ++slot) {
      if (!world_.ended(slot)) continue;
      if (invalid_starts_only && end[slot] != static_cast<int32_t>(EpisodeEnd::kInvalidStart))
        continue;
      const EpisodeResult result = world_.finish(slot);
      if (feed_.next)
        ++fed_finished_;
      else if (!sampler_)
        stream_.finish(slot);
      if (observer_.finished) observer_.finished(slot, result);
    }
  };
  if (world_.setup().observe_ended) {
    // The agents see the step an episode ended at before it is measured; an invalid start's
    // pose is seen by no system.
    finishEnded(true);
    phase.emplace("decide");
    world_.decide();
    phase.emplace("finish episodes");
    finishEnded(false);
  } else {
    finishEnded(false);
    phase.emplace("decide");
    world_.decide();
  }
  phase.emplace("observers");
  if (observer_.ticked) observer_.ticked();
  return stepped;
}

void Evaluator::prepareNextHouse() {
  // Within a batch's worth of episodes: far enough ahead that the house is usually ready when
  // its first episode starts, near enough to look at every tick.
  const auto ahead = static_cast<size_t>(world_.capacity());
  std::vector<std::string> fed;
  std::vector<const std::string*> scenes;
  if (feed_.next) {
    fed = feed_.upcoming_scenes();
    for (size_t k = 0; k < fed.size() && k < ahead; ++k) scenes.push_back(&fed[k]);
  } else {
    const std::span<const int64_t> streamed = stream_.upcoming();
    for (size_t k = 0; k < streamed.size() && k < ahead; ++k)
      scenes.push_back(&episodes_[index_of_.at(streamed[k])].episode->scene_id);
  }
  const std::string* previous = nullptr;
  for (const std::string* scene_of : scenes) {
    const std::string& scene = *scene_of;
    if (previous != nullptr && *previous == scene) continue;
    previous = &scene;
    if (!world_.housePresent(scene)) {
      world_.prepareAhead(scene);
      return;
    }
  }
}

void Evaluator::run() {
  while (!done()) tick();
}

void Evaluator::abandonRunning() {
  COW_ASSERT(sampler_);  // a dataset's stream would start the dropped episodes never again
  for (int32_t slot = 0; slot < world_.capacity(); ++slot)
    if (world_.table().get(kActive)[slot] != 0) world_.abandon(slot);
}

}  // namespace cow
