// A batched training environment over the world: num_envs slots stepped together by actions a
// learner chooses, with Gymnasium's vector semantics ("next-step" autoreset) and the reward
// system's rewards. The Python module (python/) is a thin binding of this class; every buffer it
// exposes (observations, rewards, flags) is one of the engine's columns or this class's arrays,
// never a copy.
//
// Episodes come from a dataset (the preset's built-in episodes of a split, or a file):
// - sample: env i's k-th episode is drawn uniformly from the dataset by a stream keyed by
//   (seed, i, k), so env i runs the same episodes whatever num_envs is;
// - sequential: each free env takes the dataset's next episode in order (cycling), keyed by its
//   index as cow eval keys it, so the first pass gives exactly cow eval's results.
#pragma once

#include <condition_variable>
#include <cstdint>
#include <exception>
#include <memory>
#include <mutex>
#include <optional>
#include <span>
#include <string>
#include <thread>
#include <vector>

#include "engine/config.hpp"
#include "engine/threads.hpp"
#include "run/evaluator.hpp"
#include "run/localizer_setup.hpp"
#include "run/world.hpp"
#include "scenes/catalog.hpp"
#include "scenes/episodes.hpp"
#include "systems/metrics.hpp"

namespace cow {

enum class EpisodeOrder : int32_t { kSample = 0, kSequential = 1 };

struct VectorEnvOptions {
  std::string preset = "habitat-like";
  std::string split = "val";  // of the built-in episodes, when no episodes file is given
  RewardTask task = RewardTask::kExplore;
  std::string episodes;  // habitat-format ObjectNav dataset; empty: the split's built-in one
  std::string houses;    // the house specs it names; empty: next to the episodes file
  // "key=value" config assignments, applied in order as `cow eval --set` applies them
  // (batch_size is num_envs, set with it).
  std::vector<std::string> overrides;
  int32_t num_envs = 16;
  EpisodeOrder order = EpisodeOrder::kSample;
  // The engine's own policy each tick ("fbe": its choice is expertActions(); "none": none runs).
  std::string policy = "fbe";
  std::string furniture_dir;  // empty: $COW_FURNITURE_DIR, else Debian's catalog folder
  // Every frame's CLIP image features (kClipFeatures), from the CLIP localizer's model or, with
  // the oracle, from localizer.weights (the cache's default model when empty).
  bool clip_features = false;
  // RGB frames (kRgb) for an rgb observation. Off, and with nothing else that reads them (a CLIP
  // localizer, CLIP features), the engine renders depth and instance only.
  bool rgb = true;
};

// The measurements of an episode that ended at the last step, for the env it ran in.
struct EndedEpisode {
  EpisodeResult result;
  int64_t dataset_index = -1;  // its position in the dataset
  int32_t visited_cells = 0;   // counting-grid cells its true position was in
  float episode_return = 0;    // its rewards summed, the success reward included
};

// Refuses a learner's action that is no Action value: cow::Error(where, "<who>: <action> is no
// action (0 STOP, 1 MOVE_FORWARD, ...)").
void checkAction(int64_t action, const std::string& where, const std::string& who);

class VectorEnv {
 public:
  // Loads the dataset (generating the split's built-in episodes on first use) and the localizer,
  // builds the world; cow::Error for bad options, naming what is wrong.
  explicit VectorEnv(const VectorEnvOptions& options);
  ~VectorEnv();
  VectorEnv(const VectorEnv&) = delete;
  VectorEnv& operator=(const VectorEnv&) = delete;

  int32_t numEnvs() const { return world_->capacity(); }
  const Config& config() const { return config_; }
  RewardTask task() const { return task_; }
  const std::vector<std::string>& goalTexts() const { return config_.categories; }
  const ObjectNavDataset& dataset() const { return dataset_; }
  int64_t datasetSize() const { return static_cast<int64_t>(dataset_.episodes.size()); }

  // Drops every running episode and starts new ones in every env (the first frames rendered,
  // nothing executed); `seed` replaces the run seed (episode draws and random streams).
  void reset(std::optional<uint64_t> seed = std::nullopt);
  // One step of every env: actions[num_envs], each an Action value (checked: cow::Error naming
  // the first bad one). An env whose episode ended at the previous step ignores its action and
  // starts its next episode (reward 0, not terminated).
  void step(std::span<const int32_t> actions);
  // step() on the env's own worker thread: send returns at once, recv waits for the step to end.
  // Between the two the observation buffers are being written and must not be read.
  void send(std::span<const int32_t> actions);
  void recv();
  bool stepping() const { return in_flight_; }

  // The buffers of the last step, valid until the next step/reset (they are rewritten in place).
  Table& table() { return world_->table(); }
  std::span<const float> rewards() const { return world_->table().get(kReward); }
  std::span<const uint8_t> terminated() const { return terminated_; }  // 1: ended by STOP
  std::span<const uint8_t> truncated() const { return truncated_; }    // 1: the step limit
  // [num_envs, 3] float32: each env's estimated pose (x, z, yaw), the agent's own belief.
  std::span<const float> poses() const { return poses_; }
  // The engine policy's next action per env (kAction), when it runs one.
  std::span<const int32_t> expertActions() const { return world_->table().get(kAction); }
  // Per env: the episode that ended at the last step (where terminated or truncated).
  const std::vector<EndedEpisode>& ended() const { return ended_; }
  // Per env: the dataset index of the episode it runs now.
  std::span<const int64_t> currentEpisodes() const { return current_; }
  int64_t steps() const { return steps_; }
  // The tick's per-step wall time since construction (or resetTimings), for profiling.
  std::vector<StepTiming> timings() const { return world_->timings(); }
  void resetTimings() { world_->resetTimings(); }

 private:
  EpisodeToRun draw(int32_t env);
  void checkActions(std::span<const int32_t> actions) const;
  void act(std::span<const int32_t> actions);  // writes kAction, ticks
  void tick();
  void workerLoop();

  Config config_;
  RewardTask task_;
  EpisodeOrder order_;
  std::unique_ptr<ThreadLimit> thread_limit_;
  std::unique_ptr<Catalog> catalog_;
  ObjectNavDataset dataset_;
  std::vector<EpisodeToRun> episodes_;  // the dataset's, with their goals
  LoadedLocalizer localizer_;
  std::unique_ptr<ClipStack> feature_clip_;  // the features' model when the localizer has none
  std::unique_ptr<ClipFeatureSystem> clip_features_;
  std::unique_ptr<Policy> policy_;
  std::unique_ptr<NavigationWorld> world_;
  std::unique_ptr<Evaluator> evaluator_;
  std::vector<int64_t> draws_;  // per env: episodes drawn since the last reset
  int64_t next_sequential_ = 0;
  std::vector<int64_t> current_;
  std::vector<uint8_t> terminated_, truncated_;
  std::vector<float> poses_;
  std::vector<EndedEpisode> ended_;
  std::vector<int32_t> pending_actions_;
  int64_t steps_ = 0;
  // The async worker: one thread for the env's life, woken by send().
  std::thread worker_;
  std::mutex mutex_;
  std::condition_variable wake_, finished_;
  bool in_flight_ = false, work_ready_ = false, quit_ = false;
  std::exception_ptr worker_error_;
};

}  // namespace cow
