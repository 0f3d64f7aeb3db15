#include "run/world.hpp"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <memory>
#include <string_view>

#include "components/actuation.hpp"
#include "components/episode.hpp"
#include "components/goal.hpp"
#include "components/metrics.hpp"
#include "components/observation.hpp"
#include "components/saliency.hpp"
#include "engine/error.hpp"
#include "engine/log.hpp"
#include "engine/trace.hpp"
#include "systems/failure_check.hpp"
#include "systems/odometry.hpp"

namespace cow {

struct NavigationWorld::HouseSlot {
  std::unique_ptr<LoadedHouse> house;
  int32_t users = 0;      // slots running an episode in it
  int64_t last_used = 0;  // house_clock_ when a slot last started in it
};

NavigationSetup navigationSetupFor(const Config& config) {
  checkSensorNoiseConfig(config.sensor_noise);  // before a driver writes anything
  NavigationSetup setup;
  setup.config = config;
  setup.camera.width = config.camera.width;
  setup.camera.height = config.camera.height;
  setup.camera.hfov_rad = degToRad(config.camera.hfov_deg);
  setup.camera.camera_height = config.agent.camera_height_m;
  setup.navmesh.agent_radius = config.agent.radius_m;
  setup.navmesh.agent_height = config.agent.height_m;
  setup.navmesh.max_climb = config.agent.max_climb_m;
  setup.mapping.agent_radius = config.agent.radius_m;
  setup.mapping.ceiling = config.map_obstacle_top_m;
  setup.mapping.grid = mapGridFor(config.map_cell_m);
  setup.fbe.grid = setup.mapping.grid;
  setup.fbe.forward_m = config.actions.forward_m;
  // A spin is a full turn: as many turns as 360 degrees needs (12 at 30 degrees).
  setup.fbe.spin_turns = static_cast<int32_t>(std::ceil(360.0f / config.actions.turn_deg - 1e-3f));
  setup.success.cow_distance_m = config.success_distance_m;
  setup.success.habitat_distance_m = config.habitat_success_distance_m;
  setup.headline = config.headline_success;
  setup.reward = rewardSetupFor(RewardTask::kNone, config.reward);
  return setup;
}

namespace {

// Every column of the tick: the world's own, then each system's.
void addTickColumns(const NavigationSetup& setup, bool every_slot_rgb, Policy& policy,
                    const ClipFeatureSystem* clip_features, Table& table) {
  const bool rgb = every_slot_rgb || setup.rgb_readers != RgbReaders::kNone;
  table.add(kActive);
  table.add(kSceneIndex);
  table.add(kGoalIndex);
  table.add(kPolicyRng);
  addActColumns(table);
  addRenderColumns(setup.camera, table, rgb);
  addSensorNoiseColumns(setup.config.sensor_noise, table);
  // Without depth noise nothing changes depth after render: render measures the change as it
  // replaces each frame, and no copy of the previous frame is kept (a fifth of a slot's
  // memory). With it the previous frame is kept in the noise's 16-bit disparity units.
  addFailureCheckColumns(table, setup.config.sensor_noise.depth ? PreviousFrame::kDisparity
                                                                : PreviousFrame::kMeasuredByRender);
  addOdometryColumns(table);
  addLocalizerColumns(setup.camera.width, setup.camera.height, table);
  addMapColumns(table, setup.mapping.grid);
  policy.addColumns(table);
  addMetricsColumns(table);
  if (setup.reward.task != RewardTask::kNone) addRewardColumns(table, setup.reward.grid);
  if (clip_features != nullptr) clip_features->addColumns(table);
}

std::string gigabytes(double bytes) {
  char text[32];
  std::snprintf(text, sizeof text, "%.1f GB", bytes / 1e9);
  return text;
}

// Why an agent cannot start at `start` in `house` ("" when it can): more than half a metre
// outside the house's bounds, or more than a metre from its navmesh (so no step could be taken).
std::string startProblem(const LoadedHouse& house, const Pose& start) {
  const Aabb& b = house.scene.bounds;
  const Vec3f p = start.position;
  constexpr float kMargin = 0.5f;
  char where[200];
  std::snprintf(where, sizeof where, "(%.2f, %.2f, %.2f)", p.x, p.y, p.z);
  const bool inside = p.x >= b.lo.x - kMargin && p.x <= b.hi.x + kMargin &&
                      p.y >= b.lo.y - kMargin && p.y <= b.hi.y + kMargin &&
                      p.z >= b.lo.z - kMargin && p.z <= b.hi.z + kMargin;
  if (!inside) return std::string(where) + " is outside the house";
  NavQuery query(*house.navmesh);
  if (!query.snap(p, {1.0f, 1.0f, 1.0f})) return std::string(where) + " is not on its floor";
  return "";
}

// Refuses a batch whose table would not fit in this machine's memory (with room for the houses
// and the rest of the process), before anything is allocated.
void checkTableFits(int64_t bytes_per_slot, int32_t slots) {
  const double physical =
      static_cast<double>(::sysconf(_SC_PHYS_PAGES)) * static_cast<double>(::sysconf(_SC_PAGESIZE));
  const double needed = static_cast<double>(bytes_per_slot) * slots;
  if (physical > 0 && needed > 0.8 * physical) {
    char per_slot[32];
    std::snprintf(per_slot, sizeof per_slot, "%.2f MB", static_cast<double>(bytes_per_slot) / 1e6);
    throw Error("batch_size", std::to_string(slots) + " slots need " + gigabytes(needed) +
                                  " for the agent table (" + per_slot +
                                  " a slot); this machine has " + gigabytes(physical) +
                                  ": use a smaller batch");
  }
}

}  // namespace

std::unique_ptr<Policy> makeExplorer(const NavigationSetup& setup, int32_t capacity) {
  const std::string& explorer = setup.config.explorer;
  constexpr std::string_view kLearned = "learned:";
  if (explorer == "fbe") return std::make_unique<FbePolicy>(setup.fbe, capacity);
  if (explorer == "random") return std::make_unique<RandomExplorer>(setup.fbe, capacity);
  if (explorer.starts_with(kLearned))
    return std::make_unique<LearnedExplorer>(explorer.substr(kLearned.size()), setup.fbe, capacity);
  throw Error("explorer", explorer + " needs its policy given to the world");
}

NavigationWorld::NavigationWorld(const NavigationSetup& setup, HouseLoader loader,
                                 Localizer& localizer, std::vector<std::string> goals,
                                 Policy* policy, ClipFeatureSystem* clip_features)
    : setup_(setup),
      loader_(std::move(loader)),
      localizer_(localizer),
      goals_(std::move(goals)),
      table_(setup.config.batch_size),
      sensor_noise_(setup.config.sensor_noise, setup.camera),
      slot_episodes_(static_cast<size_t>(setup.config.batch_size)),
      slot_view_points_(static_cast<size_t>(setup.config.batch_size)) {
  checkCamera(setup_.camera);
  checkMappingConfig(setup_.mapping);
  if (setup_.config.odometry == OdometryMode::kSlam)
    slam_ =
        std::make_unique<SlamSystem>(setup_.slam, setup_.camera, setup_.mapping, table_.capacity());
  if (policy == nullptr) {
    owned_policy_ = makeExplorer(setup_, table_.capacity());
    policy = owned_policy_.get();
  }
  policy_ = policy;
  policy_->setGoals(goals_);
  clip_features_ = clip_features;
  // A one-slot table first: its size times the batch is what the real one would take.
  Table probe(1);
  every_slot_rgb_ = setup_.rgb_readers == RgbReaders::kEverySlot || localizer_.readsRgb() ||
                    policy_->readsRgb() || clip_features_ != nullptr;
  addTickColumns(setup_, every_slot_rgb_, *policy_, clip_features_, probe);
  checkTableFits(probe.bytesPerSlot(), table_.capacity());
  addTickColumns(setup_, every_slot_rgb_, *policy_, clip_features_, table_);
  rebuildSceneLists();
  render_mask_.assign(static_cast<size_t>(table_.capacity()), 0);
  const TickInputs inputs{setup_,       render_scenes_, navmeshes_,   scenes_,           goals_,
                          act_scratch_, sensor_noise_,  render_mask_, slot_view_points_, localizer_,
                          *policy_,     clip_features_, slam_.get()};
  simulation_ = makeSimulationPipeline(inputs);
  agents_ = makeAgentPipeline(inputs);
}

NavigationWorld::~NavigationWorld() = default;

void NavigationWorld::rebuildSceneLists() {
  render_scenes_.clear();
  navmeshes_.clear();
  scenes_.clear();
  for (const HouseSlot& h : houses_) {
    render_scenes_.push_back(h.house ? h.house->render.get() : nullptr);
    navmeshes_.push_back(h.house ? h.house->navmesh.get() : nullptr);
    scenes_.push_back(h.house ? &h.house->scene : nullptr);
  }
  // The act system keeps navmesh queries per (thread, house index): a changed list needs new ones.
  act_scratch_.reset(navmeshes_);
}

int32_t NavigationWorld::acquireHouse(const std::string& scene_id) {
  ++house_clock_;
  for (size_t i = 0; i < houses_.size(); ++i) {
    HouseSlot& h = houses_[i];
    if (h.house && h.house->scene_id == scene_id) {
      ++h.users;
      h.last_used = house_clock_;
      return static_cast<int32_t>(i);
    }
  }
  // The house prepared ahead when it is this one (waiting for the rest of its build), else
  // prepared here. Either way the slots wait for it, and only as long as it is not ready.
  const int64_t wait_start = traceClockNs();
  PreparedHouse prepared;
  if (ahead_.house.valid() && ahead_.scene_id == scene_id) {
    const TraceScope wait("wait for house " + scene_id, -1);
    prepared = ahead_.house.get();  // rethrows the loader's error
    ahead_.scene_id.clear();
  } else {
    prepared = prepare(scene_id, false);
  }
  std::unique_ptr<LoadedHouse> loaded = std::move(prepared.house);
  ++house_preparation_.houses;
  house_preparation_.seconds += static_cast<double>(traceClockNs() - wait_start) * 1e-9;
  house_preparation_.build_seconds += prepared.seconds;
  int32_t loaded_count = 0;
  for (const HouseSlot& h : houses_) loaded_count += h.house != nullptr;
  int32_t target = -1;
  for (size_t i = 0; i < houses_.size() && target < 0; ++i)
    if (!houses_[i].house) target = static_cast<int32_t>(i);
  if (target < 0 && loaded_count >= setup_.max_loaded_houses) {
    // Evict the least recently used house no slot is in.
    for (size_t i = 0; i < houses_.size(); ++i) {
      const HouseSlot& h = houses_[i];
      if (h.users == 0 &&
          (target < 0 || h.last_used < houses_[static_cast<size_t>(target)].last_used))
        target = static_cast<int32_t>(i);
    }
  }
  if (target < 0) {
    houses_.emplace_back();
    target = static_cast<int32_t>(houses_.size()) - 1;
  }
  HouseSlot& h = houses_[static_cast<size_t>(target)];
  h.house = std::move(loaded);
  h.users = 1;
  h.last_used = house_clock_;
  rebuildSceneLists();
  return target;
}

NavigationWorld::PreparedHouse NavigationWorld::prepare(const std::string& scene_id,
                                                        bool ahead) const {
  const int64_t start = traceClockNs();
  PreparedHouse prepared;
  const int32_t track = ahead ? TraceRecorder::kHouseAheadTrack : TraceRecorder::kHouseTrack;
  const TraceScope span("load " + scene_id, track);
  Scene scene;
  {
    const TraceScope read("read scene", track);
    scene = loader_(scene_id);
  }
  prepared.house = prepareHouse(scene_id, std::move(scene), setup_.navmesh, ahead);
  prepared.seconds = static_cast<double>(traceClockNs() - start) * 1e-9;
  return prepared;
}

bool NavigationWorld::housePresent(const std::string& scene_id) const {
  if (ahead_.house.valid() && ahead_.scene_id == scene_id) return true;
  for (const HouseSlot& h : houses_)
    if (h.house && h.house->scene_id == scene_id) return true;
  return false;
}

void NavigationWorld::prepareAhead(const std::string& scene_id) {
  if (ahead_.house.valid() || housePresent(scene_id)) return;
  ahead_.scene_id = scene_id;
  ahead_.house =
      std::async(std::launch::async, [this, scene_id] { return prepare(scene_id, true); });
}

void NavigationWorld::start(int32_t slot, int64_t index, const ObjectNavEpisode& episode,
                            std::span<const ObjectGoal> goals) {
  COW_ASSERT(table_.get(kActive)[slot] == 0);
  const auto goal = std::find(goals_.begin(), goals_.end(), episode.object_category);
  if (goal == goals_.end())
    throw Error("episode " + episode.episode_id,
                "unknown goal category '" + episode.object_category + "'");
  const int32_t house = acquireHouse(episode.scene_id);
  table_.get(kSceneIndex)[slot] = house;
  table_.get(kGoalIndex)[slot] = static_cast<int32_t>(goal - goals_.begin());
  const Pose start{episode.start_position, episode.start_yaw};
  table_.get(kTruePose)[slot] = start;
  table_.get(kLocalizerFired)[slot] = 0;
  table_.get(kAction)[slot] = kNoAction;
  if (table_.has(kRgbWanted.name)) table_.get(kRgbWanted)[slot] = every_slot_rgb_ ? 1 : 0;
  resetActuationStream(table_, slot, setup_.config.seed, index);
  resetSensorNoise(table_, slot, setup_.config.seed, index);
  table_.get(kPolicyRng)[slot] = Rng(setup_.config.seed, index, rng_streams::kPolicy);
  resetFailureCheck(table_, slot);
  resetOdometry(table_, slot, start);
  resetMap(table_, slot, start, setup_.mapping.grid);
  if (slam_ != nullptr) slam_->start(slot);
  policy_->reset(table_, slot);
  resetEpisodeMetrics(table_, slot, episode.geodesic_distance);
  std::vector<Vec3f>& view_points = slot_view_points_[static_cast<size_t>(slot)];
  view_points.clear();
  for (const ObjectGoal& g : goals)
    view_points.insert(view_points.end(), g.view_points.begin(), g.view_points.end());
  if (setup_.reward.task != RewardTask::kNone)
    resetRewards(table_, slot, start, setup_.reward.grid, episode.geodesic_distance);
  const std::string problem = startProblem(*houses_[static_cast<size_t>(house)].house, start);
  if (!problem.empty()) {
    // Recorded as failed before its first step; no system ever sees the pose.
    logWarning("episode " + episode.episode_id + " (" + episode.scene_id + "): the start " +
               problem + "; recorded as invalid_start");
    table_.get(kMetricEpisodeEnd)[slot] = static_cast<int32_t>(EpisodeEnd::kInvalidStart);
  }
  SlotEpisode& e = slot_episodes_[static_cast<size_t>(slot)];
  e.index = index;
  e.episode_id = episode.episode_id;
  e.scene_id = episode.scene_id;
  e.category = episode.object_category;
  e.goals.assign(goals.begin(), goals.end());
  table_.get(kActive)[slot] = 1;
}

void NavigationWorld::simulate() { simulation_.run({table_, ticks_}); }

void NavigationWorld::decide() { agents_.run({table_, ticks_++}); }

std::vector<StepTiming> NavigationWorld::timings() const {
  std::vector<StepTiming> all = simulation_.timings();
  for (const StepTiming& t : agents_.timings()) all.push_back(t);
  return all;
}

void NavigationWorld::resetTimings() {
  simulation_.resetTimings();
  agents_.resetTimings();
}

bool NavigationWorld::ended(int32_t slot) const {
  return table_.get(kActive)[slot] != 0 &&
         table_.get(kMetricEpisodeEnd)[slot] != static_cast<int32_t>(EpisodeEnd::kRunning);
}

EpisodeResult NavigationWorld::finish(int32_t slot) {
  COW_ASSERT(table_.get(kActive)[slot] != 0);
  const SlotEpisode& e = slot_episodes_[static_cast<size_t>(slot)];
  HouseSlot& house = houses_[static_cast<size_t>(table_.get(kSceneIndex)[slot])];
  EpisodeMeasurements m = measurementsFromSlot(table_, slot);
  m.index = e.index;
  m.episode_id = e.episode_id;
  m.scene = e.scene_id;
  m.category = e.category;
  if (!m.invalid_start)
    measureEpisodeEnd(table_, slot, house.house->scene, *house.house->navmesh, e.goals, m);
  table_.get(kActive)[slot] = 0;
  --house.users;
  EpisodeResult result = evaluateEpisode(m, setup_.headline, setup_.success);
  const bool success =
      setup_.headline == SuccessDefinition::kCow ? result.success_cow : result.success_habitat;
  if (setup_.reward.task == RewardTask::kObjectNav && success)
    addTerminalReward(table_, slot, setup_.reward.values.objectnav_success);
  return result;
}

void NavigationWorld::abandon(int32_t slot) {
  COW_ASSERT(table_.get(kActive)[slot] != 0);
  table_.get(kActive)[slot] = 0;
  --houses_[static_cast<size_t>(table_.get(kSceneIndex)[slot])].users;
}

void NavigationWorld::observeRgb(int32_t slot) {
  if (!table_.has(kRgbWanted.name))
    throw Error("rgb", "the world was made with no reader of colour (RgbReaders::kNone)");
  table_.get(kRgbWanted)[slot] = 1;
}

int64_t NavigationWorld::episodeIndex(int32_t slot) const {
  return slot_episodes_[static_cast<size_t>(slot)].index;
}
const std::string& NavigationWorld::episodeId(int32_t slot) const {
  return slot_episodes_[static_cast<size_t>(slot)].episode_id;
}
const std::string& NavigationWorld::episodeCategory(int32_t slot) const {
  return slot_episodes_[static_cast<size_t>(slot)].category;
}
const std::vector<ObjectGoal>& NavigationWorld::episodeGoals(int32_t slot) const {
  return slot_episodes_[static_cast<size_t>(slot)].goals;
}
const std::string& NavigationWorld::episodeScene(int32_t slot) const {
  return slot_episodes_[static_cast<size_t>(slot)].scene_id;
}

int32_t NavigationWorld::loadedHouses() const {
  int32_t n = 0;
  for (const HouseSlot& h : houses_) n += h.house != nullptr;
  return n;
}

int64_t NavigationWorld::loadedHouseBytes() const {
  int64_t bytes = 0;
  for (const HouseSlot& h : houses_) {
    if (!h.house) continue;
    const SceneMesh& mesh = h.house->scene.mesh;
    bytes += static_cast<int64_t>(mesh.positions.size() * sizeof(Vec3f) +
                                  mesh.uvs.size() * sizeof(Vec2f) +
                                  mesh.triangles.size() * (sizeof(mesh.triangles[0]) + 8));
    for (const Texture& t : h.house->scene.textures) bytes += static_cast<int64_t>(t.rgb.size());
  }
  return bytes;
}

}  // namespace cow
