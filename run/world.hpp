// The batched ObjectNav world: the agent table with every column of the tick, the houses its
// episodes run in (loaded on demand, least recently used evicted), and the tick itself (see
// makeSimulationPipeline and makeAgentPipeline in run/pipeline.cpp). Episodes start in free slots
// and end by STOP or the step limit; the Evaluator (run/evaluator.hpp) streams them in and hands
// out their results.
#pragma once

#include <cstdint>
#include <functional>
#include <future>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "components/camera.hpp"
#include "engine/config.hpp"
#include "engine/pipeline.hpp"
#include "engine/table.hpp"
#include "run/houses.hpp"
#include "scenes/episodes.hpp"
#include "scenes/navmesh.hpp"
#include "scenes/scene.hpp"
#include "systems/act.hpp"
#include "systems/clip_features.hpp"
#include "systems/localize/localizer.hpp"
#include "systems/mapping.hpp"
#include "systems/metrics.hpp"
#include "systems/policy/fbe.hpp"
#include "systems/policy/learned.hpp"
#include "systems/policy/policy.hpp"
#include "systems/render.hpp"
#include "systems/reward.hpp"
#include "systems/sensor_noise.hpp"
#include "systems/slam.hpp"

namespace cow {

// The scene of the house an episode names (its id); throws cow::Error for a missing or malformed
// house. The world builds the render BVH and the navmesh for it (run/houses.hpp).
using HouseLoader = std::function<Scene(const std::string& scene_id)>;

// Who reads the RGB frames (kRgb) from outside the tick.
enum class RgbReaders {
  kNone,         // no one: the world renders depth and instance only
  kMarkedSlots,  // the slots NavigationWorld::observeRgb marks, for their episode (videos)
  kEverySlot,    // every slot (an rgb observation)
};

// Every system's settings, derived from one Config by navigationSetupFor().
struct NavigationSetup {
  Config config;
  Camera camera;
  NavMeshParams navmesh;  // the agent's body
  FbeConfig fbe;
  MappingConfig mapping;
  SlamConfig slam;  // drift correction, when config.odometry is slam
  SuccessThresholds success;
  int32_t max_loaded_houses = 4;  // houses kept in memory (more while more are in use)
  // Off: no action is ever judged failed, so odometry integrates every intended action (the
  // exploration benchmark's ablation).
  bool failure_check = true;
  SuccessDefinition headline = SuccessDefinition::kCow;  // the success SPL and summaries use
  // The training reward the tick computes; task none (evaluation): no reward step at all.
  RewardSetup reward;
  // Training: the step an episode ends at is drawn and the agent half runs on it before the
  // episode is measured, so that its final observation shows where the last action led (the
  // Evaluator orders the tick so). Evaluation: an ended episode is neither drawn nor seen again.
  bool observe_ended = false;
  // Who reads the RGB frames outside the tick. A system that reads them (a CLIP localizer, CLIP
  // features, a policy that says so) makes it every slot; with none, no kRgb column at all. A
  // slot no one reads gets depth and instance only: the same results, less render time.
  RgbReaders rgb_readers = RgbReaders::kEverySlot;
};

// The one place a Config becomes the systems' settings: the camera, the navmesh's body (agent
// radius, height, climb), the map's inflation (agent radius) and obstacle band
// (map_obstacle_top_m), FBE's step and spin (actions), the
// success thresholds and the headline definition, the reward values (task none). Failure
// checking stays on.
NavigationSetup navigationSetupFor(const Config& config);

// The explorer setup.config.explorer names (fbe, random, learned:FILE) for `capacity` slots;
// cow::Error for python (a function only its caller has) and for a bad network file.
std::unique_ptr<Policy> makeExplorer(const NavigationSetup& setup, int32_t capacity);

class NavigationWorld {
 public:
  // `goals` are the goal texts episodes may name (kGoalIndex indexes them).
  // `policy`: the explorer to run; nullptr: the one setup.config.explorer names (makeExplorer),
  // owned.
  // `clip_features`: when given, the agent half also writes every new frame's CLIP image
  // features (kClipFeatures) for a learner; it must outlive the world.
  NavigationWorld(const NavigationSetup& setup, HouseLoader loader, Localizer& localizer,
                  std::vector<std::string> goals, Policy* policy = nullptr,
                  ClipFeatureSystem* clip_features = nullptr);
  ~NavigationWorld();
  NavigationWorld(const NavigationWorld&) = delete;
  NavigationWorld& operator=(const NavigationWorld&) = delete;

  int32_t capacity() const { return table_.capacity(); }
  Table& table() { return table_; }
  const Table& table() const { return table_; }
  // The drift correction (odometry=slam), else nullptr.
  const SlamSystem* slam() const { return slam_.get(); }
  // The two halves' steps, timed (simulation first, then the agents), and a fresh start.
  std::vector<StepTiming> timings() const;
  void resetTimings();

  // Starts `episode` in the free `slot`: loads its house if needed, places the agent, resets
  // every system's per-slot state; no action is chosen yet (kAction = kNoAction). `goals` are
  // the episode's goal instances (view points included). An unknown goal category raises
  // cow::Error.
  void start(int32_t slot, int64_t index, const ObjectNavEpisode& episode,
             std::span<const ObjectGoal> goals);
  // A tick is simulate() then decide() (run/pipeline.cpp); the Evaluator finishes the episodes
  // that ended between the two, so between ticks every column of an active slot describes one
  // instant: the frame rendered at the true pose, the estimate and map updated from it, and the
  // action chosen from them.
  // The simulation half for every active slot: act (the chosen action), metrics, render (the
  // episodes still running).
  void simulate();
  // The agent half for every active slot: failure check, odometry, localize, slam (when on),
  // mapping, policy.
  void decide();
  // Whether the slot's episode ended in the last simulate() (STOP or the step limit).
  bool ended(int32_t slot) const;
  // The ended episode's metrics (setup().success thresholds, setup().headline); frees the slot.
  EpisodeResult finish(int32_t slot);
  // Frees a running slot without measuring its episode (a training loop's reset).
  void abandon(int32_t slot);
  // Right after start(slot, ...): the slot's frames get colour until its episode ends, for a
  // reader outside the tick (RgbReaders::kMarkedSlots; a video). Nothing when every slot gets
  // colour anyway.
  void observeRgb(int32_t slot);
  // The run seed of the episodes started from now on (their random streams).
  void setSeed(uint64_t seed) { setup_.config.seed = seed; }

  // The setup the world runs with (its camera, for readers of the image columns).
  const NavigationSetup& setup() const { return setup_; }
  // The episode started in `slot` (its index in the dataset, the dataset's id for it, goal
  // category and goal instances); kept after finish until the slot starts another, so an ended
  // episode can still be described.
  int64_t episodeIndex(int32_t slot) const;
  const std::string& episodeId(int32_t slot) const;
  const std::string& episodeCategory(int32_t slot) const;
  const std::vector<ObjectGoal>& episodeGoals(int32_t slot) const;
  const std::string& episodeScene(int32_t slot) const;

  // Houses in memory and the bytes their geometry takes (for the run log).
  int32_t loadedHouses() const;
  int64_t loadedHouseBytes() const;
  // Starts preparing the house `scene_id` names on a background thread, so that the episode
  // that needs it waits less (or not at all) when it starts; nothing when that house is loaded
  // or being prepared, or another is being prepared. Episodes start when they would have
  // without it: results and their order do not change. A loader error is raised when the
  // house is needed, by start().
  void prepareAhead(const std::string& scene_id);
  // Whether the house is loaded or being prepared ahead.
  bool housePresent(const std::string& scene_id) const;

  // The houses this world has prepared (read, render BVH and navmesh built) since it was made:
  // the wall time its slots waited for them, and the time the preparations took wherever they
  // ran (ahead, on a background thread, or when needed).
  struct HousePreparation {
    int64_t houses = 0;
    double seconds = 0;        // waited
    double build_seconds = 0;  // spent preparing
  };
  const HousePreparation& housePreparation() const { return house_preparation_; }

 private:
  struct HouseSlot;
  int32_t acquireHouse(const std::string& scene_id);
  struct PreparedHouse {
    std::unique_ptr<LoadedHouse> house;
    double seconds = 0;  // what preparing it took
  };
  // Reads the house and builds its render scene and navmesh (any thread: the loader and the
  // setup are read only); `ahead`: on the trace's tracks for houses prepared ahead.
  PreparedHouse prepare(const std::string& scene_id, bool ahead) const;
  void rebuildSceneLists();

  NavigationSetup setup_;
  bool every_slot_rgb_ = false;  // every slot's frames get colour (kRgbWanted at start)
  HouseLoader loader_;
  Localizer& localizer_;
  std::vector<std::string> goals_;
  Table table_;
  Pipeline simulation_, agents_;
  std::vector<int32_t> render_mask_;  // per slot: drawn this tick (running), allocated once
  int64_t ticks_ = 0;
  int64_t house_clock_ = 0;
  HousePreparation house_preparation_;
  std::vector<HouseSlot> houses_;
  std::vector<const RenderScene*> render_scenes_;
  std::vector<const NavMesh*> navmeshes_;
  std::vector<const Scene*> scenes_;
  ActScratch act_scratch_;
  SensorNoiseSystem sensor_noise_;
  std::unique_ptr<SlamSystem> slam_;  // odometry=slam only
  std::unique_ptr<Policy> owned_policy_;
  Policy* policy_ = nullptr;
  ClipFeatureSystem* clip_features_ = nullptr;
  // Per slot, set at start: the episode's identity and its goal instances.
  struct SlotEpisode {
    int64_t index = -1;
    std::string episode_id, scene_id, category;
    std::vector<ObjectGoal> goals;
  };
  std::vector<SlotEpisode> slot_episodes_;
  // Per slot: every view point of its goals, for the ObjectNav reward's distance.
  std::vector<std::vector<Vec3f>> slot_view_points_;
  // The house being prepared ahead, if any. Last, so that it is destroyed first: its thread
  // reads the loader and the setup.
  struct HouseAhead {
    std::string scene_id;
    std::future<PreparedHouse> house;
  };
  HouseAhead ahead_;
};

// Everything the tick's steps read besides the table: the settings, the loaded houses by scene
// index, the goal texts, and the systems' own state. The world owns each; the steps hold these
// references for its lifetime.
struct TickInputs {
  const NavigationSetup& setup;
  const std::vector<const RenderScene*>& render_scenes;
  const std::vector<const NavMesh*>& navmeshes;
  const std::vector<const Scene*>& scenes;
  const std::vector<std::string>& goals;
  ActScratch& act_scratch;
  SensorNoiseSystem& sensor_noise;
  std::vector<int32_t>& render_mask;                   // per slot: drawn this tick
  const std::vector<std::vector<Vec3f>>& view_points;  // per slot: its goals' view points
  Localizer& localizer;
  Policy& policy;
  ClipFeatureSystem* clip_features;  // nullptr: no CLIP features step
  SlamSystem* slam;                  // nullptr: no slam step (dead reckoning or the true pose)
};

// The two halves of the tick, in order, each step saying what it reads and writes
// (run/pipeline.cpp).
Pipeline makeSimulationPipeline(const TickInputs& in);
Pipeline makeAgentPipeline(const TickInputs& in);

}  // namespace cow
