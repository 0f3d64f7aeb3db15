#include "run/vector_env.hpp"

#include <algorithm>
#include <cstdlib>
#include <set>
#include <utility>

#include "components/action.hpp"
#include "components/episode.hpp"
#include "components/odometry.hpp"
#include "engine/error.hpp"
#include "engine/rng.hpp"
#include "run/benchmark.hpp"
#include "run/houses.hpp"
#include "systems/localize/oracle.hpp"

namespace cow {
namespace {

// The engine runs no policy of its own: kAction is whatever the learner wrote.
class NoPolicy final : public Policy {
 public:
  const char* name() const override { return "none"; }
  void addColumns(Table&) override {}
  void reset(Table&, int32_t) override {}
  int64_t act(Table&) override { return 0; }
};

// Sampled episodes' stream keys, apart from every dataset index: env and draw in separate bits.
constexpr int64_t kSampledKeyBase = int64_t{1} << 62;
constexpr int32_t kDrawBits = 32;

Config configFor(const VectorEnvOptions& options) {
  if (options.num_envs < 1) throw Error("num_envs", "must be at least 1");
  Config config = presetConfig(options.preset);
  for (const std::string& assignment : options.overrides) applyOverride(config, assignment);
  setConfigValue(config, "batch_size", std::to_string(options.num_envs), "num_envs");
  return config;
}

CatalogPaths catalogPaths(const VectorEnvOptions& options) {
  CatalogPaths paths;
  if (!options.furniture_dir.empty()) {
    paths.furniture_dir = options.furniture_dir;
  } else if (const char* env = std::getenv("COW_FURNITURE_DIR"); env != nullptr && *env != 0) {
    paths.furniture_dir = env;
  }
  return paths;
}

}  // namespace

void checkAction(int64_t action, const std::string& where, const std::string& who) {
  if (action >= 0 && action < kActionCount) return;
  throw Error(where, who + ": " + std::to_string(action) +
                         " is no action (0 STOP, 1 MOVE_FORWARD, 2 TURN_LEFT, 3 TURN_RIGHT)");
}

VectorEnv::VectorEnv(const VectorEnvOptions& options)
    : config_(configFor(options)), task_(options.task), order_(options.order) {
  if (options.policy != "fbe" && options.policy != "none")
    throw Error("policy", "unknown policy '" + options.policy + "' (known: fbe, none)");
  if (task_ == RewardTask::kNone) throw Error("task", "must be explore or objectnav");
  thread_limit_ = std::make_unique<ThreadLimit>(config_.threads);
  // The localizer first: missing CLIP weights fail before any house is generated.
  localizer_ = loadLocalizer(config_.localizer, OracleLocalizer{}.minFraction());
  catalog_ = std::make_unique<Catalog>(Catalog::open(catalogPaths(options)));
  const DefaultBenchmark files =
      chooseDataset(*catalog_, options.preset, options.episodes, options.houses, options.split);
  dataset_ = readObjectNavDataset(files.episodes);
  if (dataset_.episodes.empty()) throw Error(files.episodes.string(), "holds no episodes");
  for (const ObjectNavEpisode& e : dataset_.episodes)
    if (std::find(config_.categories.begin(), config_.categories.end(), e.object_category) ==
        config_.categories.end())
      throw Error(files.episodes.string(), "episode " + e.episode_id + ": category '" +
                                               e.object_category + "' is not one of the " +
                                               config_.preset + " categories");
  keepEpisodeCategories(dataset_, config_.episode_categories, config_.categories, files.episodes);
  episodes_ = datasetEpisodes(dataset_);
  NavigationSetup setup = navigationSetupFor(config_);
  setup.reward = rewardSetupFor(task_, config_.reward);
  setup.observe_ended = true;
  setup.rgb_readers = options.rgb ? RgbReaders::kEverySlot : RgbReaders::kNone;
  // Every house of a small dataset stays loaded: a training loop starts episodes all the time,
  // and reloading a house costs more than hundreds of steps.
  std::set<std::string> scenes;
  for (const ObjectNavEpisode& e : dataset_.episodes) scenes.insert(e.scene_id);
  setup.max_loaded_houses =
      std::max(setup.max_loaded_houses, std::min(static_cast<int32_t>(scenes.size()), 16));
  if (options.policy == "none") policy_ = std::make_unique<NoPolicy>();
  if (options.clip_features) {
    clip_features_ = std::make_unique<ClipFeatureSystem>(
        featureModel(localizer_, config_.localizer, feature_clip_));
  }
  world_ = std::make_unique<NavigationWorld>(setup, houseLoaderFor(files.houses, *catalog_),
                                             *localizer_.localizer, config_.categories,
                                             policy_.get(), clip_features_.get());
  const auto n = static_cast<size_t>(world_->capacity());
  draws_.assign(n, 0);
  current_.assign(n, -1);
  terminated_.assign(n, 0);
  truncated_.assign(n, 0);
  poses_.assign(3 * n, 0.0f);
  ended_.resize(n);
  pending_actions_.resize(n);
  EvaluatorObserver observer;
  observer.finished = [this](int32_t slot, const EpisodeResult& result) {
    const auto s = static_cast<size_t>(slot);
    EndedEpisode& e = ended_[s];
    e.result = result;
    e.dataset_index = current_[s];
    e.visited_cells = world_->table().get(kVisitedCount)[s];
    e.episode_return = world_->table().get(kEpisodeReturn)[s];
    const bool by_limit = !result.stopped && result.failure_reason != FailureReason::kInvalidStart;
    truncated_[s] = by_limit ? 1 : 0;
    terminated_[s] = by_limit ? 0 : 1;
  };
  evaluator_ = std::make_unique<Evaluator>(
      *world_, [this](int32_t slot) { return draw(slot); }, observer);
  reset(std::nullopt);
}

VectorEnv::~VectorEnv() {
  if (worker_.joinable()) {
    {
      std::unique_lock lock(mutex_);
      finished_.wait(lock, [this] { return !work_ready_; });
      quit_ = true;
    }
    wake_.notify_all();
    worker_.join();
  }
}

EpisodeToRun VectorEnv::draw(int32_t env) {
  const auto e = static_cast<size_t>(env);
  const int64_t n = datasetSize();
  int64_t index = 0, key = 0;
  if (order_ == EpisodeOrder::kSample) {
    const int64_t k = draws_[e]++;
    key = kSampledKeyBase + (int64_t{env} << kDrawBits) + k;
    Rng rng(config_.seed, key, rng_streams::kEpisodeDraw);
    index = rng.uniformInt(0, n - 1);
  } else {
    key = next_sequential_++;
    index = key % n;
  }
  current_[e] = index;
  EpisodeToRun run = episodes_[static_cast<size_t>(index)];
  run.id = key;
  return run;
}

void VectorEnv::tick() {
  std::fill(terminated_.begin(), terminated_.end(), uint8_t{0});
  std::fill(truncated_.begin(), truncated_.end(), uint8_t{0});
  steps_ += evaluator_->tick();
  const std::span<const Pose> estimate = world_->table().get(kEstimatedPose);
  for (size_t s = 0; s < estimate.size(); ++s) {
    poses_[3 * s] = estimate[s].position.x;
    poses_[3 * s + 1] = estimate[s].position.z;
    poses_[3 * s + 2] = estimate[s].yaw;
  }
}

void VectorEnv::reset(std::optional<uint64_t> seed) {
  if (in_flight_) throw Error("reset", "a step is in flight: recv() it first");
  evaluator_->abandonRunning();
  if (seed) {
    config_.seed = *seed;
    world_->setSeed(*seed);
  }
  std::fill(draws_.begin(), draws_.end(), 0);
  next_sequential_ = 0;
  tick();
}

void VectorEnv::checkActions(std::span<const int32_t> actions) const {
  if (static_cast<int32_t>(actions.size()) != numEnvs())
    throw Error("actions", "expected " + std::to_string(numEnvs()) +
                               " actions (one per env), got " + std::to_string(actions.size()));
  for (size_t i = 0; i < actions.size(); ++i)
    checkAction(actions[i], "actions", "env " + std::to_string(i));
}

void VectorEnv::act(std::span<const int32_t> actions) {
  const std::span<int32_t> chosen = world_->table().get(kAction);
  std::copy(actions.begin(), actions.end(), chosen.begin());
  tick();
}

void VectorEnv::step(std::span<const int32_t> actions) {
  if (in_flight_) throw Error("step", "a step is in flight: recv() it first");
  checkActions(actions);
  act(actions);
}

void VectorEnv::send(std::span<const int32_t> actions) {
  if (in_flight_) throw Error("send", "a step is in flight: recv() it first");
  checkActions(actions);
  pending_actions_.assign(actions.begin(), actions.end());
  if (!worker_.joinable()) worker_ = std::thread([this] { workerLoop(); });
  {
    std::lock_guard lock(mutex_);
    work_ready_ = true;
    worker_error_ = nullptr;
  }
  in_flight_ = true;
  wake_.notify_all();
}

void VectorEnv::recv() {
  if (!in_flight_) throw Error("recv", "no step in flight: send() actions first");
  std::unique_lock lock(mutex_);
  finished_.wait(lock, [this] { return !work_ready_; });
  in_flight_ = false;
  if (worker_error_) std::rethrow_exception(std::exchange(worker_error_, nullptr));
}

void VectorEnv::workerLoop() {
  std::unique_lock lock(mutex_);
  for (;;) {
    wake_.wait(lock, [this] { return work_ready_ || quit_; });
    if (quit_) return;
    lock.unlock();
    std::exception_ptr error;
    try {
      act(pending_actions_);
    } catch (...) {
      error = std::current_exception();
    }
    lock.lock();
    worker_error_ = error;
    work_ready_ = false;
    finished_.notify_all();
  }
}

}  // namespace cow
