// Every Config field the run layer derives settings from changes the behaviour it names
// (navigationSetupFor is the one place that derives them).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <string>
#include <vector>

#include "components/action.hpp"
#include "components/episode.hpp"
#include "components/explore.hpp"
#include "components/map.hpp"
#include "components/observation.hpp"
#include "components/reward.hpp"
#include "run/evaluator.hpp"
#include "run/houses.hpp"
#include "run/world.hpp"
#include "systems/localize/clip.hpp"
#include "systems/localize/oracle.hpp"
#include "systems/policy/fbe.hpp"
#include "tests/run/apartment.hpp"

namespace cow {
namespace {

const testing::Apartment& apartment() { return testing::apartment(12); }

Config baseConfig() {
  Config config = presetConfig("robothor-like");
  config.batch_size = 12;
  config.max_steps = 300;
  return config;
}

// Every episode of the apartment under `config`, by episode id.
std::map<int64_t, EpisodeResult> evaluate(const Config& config) {
  const testing::Apartment& a = apartment();
  OracleLocalizer oracle;
  NavigationWorld world(
      navigationSetupFor(config), [&](const std::string&) { return a.scene; }, oracle,
      config.categories);
  const ObjectNavDataset dataset = a.dataset();
  std::map<int64_t, EpisodeResult> results;
  EvaluatorObserver observer;
  observer.finished = [&](int32_t, const EpisodeResult& r) { results[r.index] = r; };
  Evaluator(world, datasetEpisodes(dataset), {}, observer).run();
  return results;
}

int32_t count(const std::map<int64_t, EpisodeResult>& results, bool EpisodeResult::*flag) {
  int32_t n = 0;
  for (const auto& [id, r] : results) n += r.*flag;
  return n;
}

TEST(ConfigTruth, SuccessDistancesAndHeadlineDecideSuccess) {
  const std::map<int64_t, EpisodeResult> base = evaluate(baseConfig());
  ASSERT_EQ(base.size(), 12u);
  const int32_t stopped = count(base, &EpisodeResult::stopped);
  const int32_t cow = count(base, &EpisodeResult::success_cow);
  ASSERT_GT(cow, 0) << "the oracle navigator succeeds somewhere";

  // success_distance_m: CoW's radius. Nothing is within 1 mm of a goal's footprint.
  Config tight = baseConfig();
  tight.success_distance_m = 0.001f;
  const std::map<int64_t, EpisodeResult> none = evaluate(tight);
  EXPECT_EQ(count(none, &EpisodeResult::success_cow), 0);

  // habitat_success_distance_m: Habitat's radius. Within 100 m, every STOP succeeds.
  ASSERT_GT(stopped, 0);
  Config loose = baseConfig();
  loose.habitat_success_distance_m = 100.0f;
  const std::map<int64_t, EpisodeResult> all = evaluate(loose);
  EXPECT_EQ(count(all, &EpisodeResult::success_habitat), stopped);

  // headline_success: which success SPL is computed with (robothor-like's is CoW's). Within
  // 1 mm of a view point no STOP succeeds by Habitat's definition, so every SPL is 0.
  Config habitat = baseConfig();
  habitat.headline_success = SuccessDefinition::kHabitat;
  habitat.habitat_success_distance_m = 0.001f;
  const std::map<int64_t, EpisodeResult> by_habitat = evaluate(habitat);
  EXPECT_EQ(count(by_habitat, &EpisodeResult::success_habitat), 0);
  int32_t differs = 0;
  for (const auto& [id, r] : by_habitat) {
    EXPECT_EQ(r.spl > 0, r.success_habitat) << id;
    EXPECT_EQ(base.at(id).spl > 0, base.at(id).success_cow) << id;
    differs += r.spl != base.at(id).spl;
  }
  EXPECT_EQ(differs, cow);
}

// Every episode of the apartment with the reward system on: its result, return and visited
// cells, by episode id.
struct Rewarded {
  EpisodeResult result;
  float episode_return = 0;
  int32_t visited = 0;
};
std::map<int64_t, Rewarded> evaluateWithRewards(const Config& config, RewardTask task) {
  const testing::Apartment& a = apartment();
  OracleLocalizer oracle;
  NavigationSetup setup = navigationSetupFor(config);
  setup.reward = rewardSetupFor(task, config.reward);
  NavigationWorld world(
      setup, [&](const std::string&) { return a.scene; }, oracle, config.categories);
  const ObjectNavDataset dataset = a.dataset();
  std::map<int64_t, Rewarded> results;
  EvaluatorObserver observer;
  observer.finished = [&](int32_t slot, const EpisodeResult& r) {
    results[r.index] = {r, world.table().get(kEpisodeReturn)[slot],
                        world.table().get(kVisitedCount)[slot]};
  };
  Evaluator(world, datasetEpisodes(dataset), {}, observer).run();
  return results;
}

TEST(ConfigTruth, RewardValuesShapeTheReturns) {
  // explore: the return is the count reward summed, visited cells times the cell reward (the
  // start's own cell earns nothing) plus the step reward per step.
  Config config = baseConfig();
  config.reward.explore_new_cell = 0.5f;
  config.reward.explore_step = -0.25f;
  const std::map<int64_t, Rewarded> explore = evaluateWithRewards(config, RewardTask::kExplore);
  ASSERT_EQ(explore.size(), 12u);
  const std::map<int64_t, EpisodeResult> plain = evaluate(baseConfig());
  for (const auto& [id, r] : explore) {
    EXPECT_EQ(r.result, plain.at(id)) << "rewards change no result";
    EXPECT_GT(r.visited, 5) << id;
    EXPECT_NEAR(r.episode_return, 0.5f * (r.visited - 1) - 0.25f * r.result.steps, 1e-3f) << id;
  }
  // A smaller counting cell counts more cells on the same walks.
  config.reward.explore_cell_m = 0.0625f;
  const std::map<int64_t, Rewarded> finer = evaluateWithRewards(config, RewardTask::kExplore);
  for (const auto& [id, r] : finer) EXPECT_GT(r.visited, explore.at(id).visited) << id;

  // objectnav: the success reward is added at a successful end, and only there.
  Config objectnav = baseConfig();
  const std::map<int64_t, Rewarded> base = evaluateWithRewards(objectnav, RewardTask::kObjectNav);
  objectnav.reward.objectnav_success = 7.0f;
  const std::map<int64_t, Rewarded> seven = evaluateWithRewards(objectnav, RewardTask::kObjectNav);
  int32_t successes = 0;
  for (const auto& [id, r] : seven) {
    const float added = r.episode_return - base.at(id).episode_return;
    EXPECT_NEAR(added, r.result.success_cow ? 7.0f - 2.5f : 0.0f, 1e-4f) << id;
    successes += r.result.success_cow;
  }
  EXPECT_GT(successes, 0);
  // The step and progress values: with progress 0 and step -1 the return is -steps, plus 2.5
  // for a success.
  objectnav.reward = RewardConfig{};
  objectnav.reward.objectnav_progress = 0.0f;
  objectnav.reward.objectnav_step = -1.0f;
  for (const auto& [id, r] : evaluateWithRewards(objectnav, RewardTask::kObjectNav))
    EXPECT_NEAR(r.episode_return, -r.result.steps + (r.result.success_cow ? 2.5f : 0.0f), 1e-3f)
        << id;
}

TEST(ConfigTruth, RandomExplorerRoamsByItsStreamAndExploitsAsFbe) {
  const testing::Apartment& a = apartment();
  Config config = baseConfig();
  config.explorer = "random";
  // Every action of an episode, whether FBE was exploiting when it was chosen, and whether the
  // failure check had just flagged a forward step.
  struct Trace {
    std::vector<int32_t> actions;
    std::vector<int32_t> exploiting;
    std::vector<int32_t> forward_failed;
  };
  const auto run = [&](int32_t batch) {
    Config c = config;
    c.batch_size = batch;
    OracleLocalizer oracle;
    NavigationWorld world(
        navigationSetupFor(c), [&](const std::string&) { return a.scene; }, oracle, c.categories);
    const ObjectNavDataset dataset = a.dataset();
    std::map<int64_t, EpisodeResult> results;
    std::map<int64_t, Trace> traces;
    EvaluatorObserver observer;
    observer.ticked = [&] {
      const ForwardFailures forward_failed(world.table());
      for (int32_t s = 0; s < world.capacity(); ++s) {
        if (world.table().get(kActive)[s] == 0) continue;
        Trace& t = traces[world.episodeIndex(s)];
        t.actions.push_back(world.table().get(kAction)[s]);
        t.exploiting.push_back(world.table().get(kFbeMode)[s] ==
                               static_cast<int32_t>(FbeMode::kExploit));
        t.forward_failed.push_back(forward_failed(static_cast<size_t>(s)));
      }
    };
    observer.finished = [&](int32_t, const EpisodeResult& r) { results[r.index] = r; };
    Evaluator(world, datasetEpisodes(dataset), {}, observer).run();
    return std::make_pair(results, traces);
  };
  const auto [results, traces] = run(12);
  ASSERT_EQ(results.size(), 12u);
  int32_t exploited = 0, successes = 0, turned = 0;
  for (const auto& [id, t] : traces) {
    // While it explores, its actions are the episode's policy stream, draw by draw: a turn
    // right after a failed forward step.
    Rng stream(config.seed, id, rng_streams::kPolicy);
    for (size_t k = 0; k < t.actions.size(); ++k) {
      if (t.exploiting[k]) continue;
      EXPECT_EQ(t.actions[k], stream.uniformInt(t.forward_failed[k] ? 2 : 1, 3))
          << "episode " << id << " step " << k;
      turned += t.forward_failed[k];
    }
    exploited += std::count(t.exploiting.begin(), t.exploiting.end(), 1) > 0;
    successes += results.at(id).success_cow;
  }
  EXPECT_GT(exploited, 0) << "the localizer fires and the exploit takes over";
  EXPECT_GT(turned, 0) << "the failure check runs and flags forward steps";
  EXPECT_GT(successes, 0);
  // Not FBE: other walks, and results independent of the batch.
  const std::map<int64_t, EpisodeResult> fbe = evaluate(baseConfig());
  int32_t differ = 0;
  for (const auto& [id, r] : results) differ += r.path_length != fbe.at(id).path_length;
  EXPECT_GT(differ, 6);
  EXPECT_EQ(run(3).first, results);
}

TEST(ConfigTruth, TurnAngleSetsTheLengthOfTheOpeningSpin) {
  const testing::Apartment& a = apartment();
  for (const auto& [turn_deg, turns] : std::vector<std::pair<float, int32_t>>{{30, 12}, {45, 8}}) {
    Config config = baseConfig();
    config.batch_size = 1;
    config.actions.turn_deg = turn_deg;
    const NavigationSetup setup = navigationSetupFor(config);
    EXPECT_EQ(setup.fbe.spin_turns, turns);
    OracleLocalizer oracle;
    NavigationWorld world(setup, [&](const std::string&) { return a.scene; }, oracle,
                          {"(nothing)"});
    ObjectNavEpisode episode = a.sampled.episodes[0];
    episode.object_category = "(nothing)";  // never fires: the agent only explores
    world.start(0, 0, episode, {});
    int32_t spin_ticks = 0;  // ticks whose action was a TURN_LEFT of the opening spin
    for (int32_t tick = 0; tick < 20; ++tick) {
      world.simulate();
      world.decide();
      if (world.table().get(kFbeMode)[0] != static_cast<int32_t>(FbeMode::kSpin)) break;
      EXPECT_EQ(world.table().get(kAction)[0], static_cast<int32_t>(Action::kTurnLeft));
      ++spin_ticks;
    }
    EXPECT_EQ(spin_ticks, turns) << turn_deg << " degrees a turn";
  }
}

TEST(ConfigTruth, AgentBodyShapesTheNavmesh) {
  const testing::Apartment& a = apartment();
  const auto area = [&](const Config& config) {
    return prepareHouse("apartment", a.scene, navigationSetupFor(config).navmesh)
        ->navmesh->navigableArea();
  };
  const float base = area(baseConfig());
  Config wide = baseConfig();
  wide.agent.radius_m = 0.35f;
  EXPECT_LT(area(wide), base * 0.9f) << "a wider body fits in less of the floor";
  Config tall = baseConfig();
  tall.agent.height_m = 2.0f;
  EXPECT_LT(area(tall), base) << "a taller body no longer fits under tables";
  Config climber = baseConfig();
  climber.agent.max_climb_m = 0.0f;
  const NavigationSetup setup = navigationSetupFor(climber);
  EXPECT_EQ(setup.navmesh.max_climb, 0.0f);
  EXPECT_FLOAT_EQ(navigationSetupFor(wide).mapping.agent_radius, 0.35f);
}

TEST(ConfigTruth, ForwardStepReachesThePolicy) {
  Config config = baseConfig();
  config.actions.forward_m = 0.4f;
  EXPECT_FLOAT_EQ(navigationSetupFor(config).fbe.forward_m, 0.4f);
}

TEST(ConfigTruth, ObstacleTopReachesMapping) {
  Config config = baseConfig();
  EXPECT_FLOAT_EQ(navigationSetupFor(config).mapping.ceiling, 1.3f);
  config.map_obstacle_top_m = 1.9f;
  EXPECT_FLOAT_EQ(navigationSetupFor(config).mapping.ceiling, 1.9f);
  // Whole episodes: the apartment's wall cabinets and shelves above 1.3 m are obstacles now.
  const std::map<int64_t, EpisodeResult> base = evaluate(baseConfig());
  const std::map<int64_t, EpisodeResult> other = evaluate(config);
  ASSERT_EQ(other.size(), base.size());
  int32_t differs = 0;
  for (const auto& [id, r] : other) differs += r.steps != base.at(id).steps;
  EXPECT_GT(differs, 0);
}

TEST(ConfigTruth, MapCellSetsTheGridOfEveryMap) {
  const testing::Apartment& a = apartment();
  // Square metres of floor the map knows to be free after the opening spin.
  const auto free_area_after_spin = [&](const Config& config) {
    const NavigationSetup setup = navigationSetupFor(config);
    OracleLocalizer oracle;
    NavigationWorld world(setup, [&](const std::string&) { return a.scene; }, oracle,
                          {"(nothing)"});
    EXPECT_EQ(world.table().info(kMapOccupancy.name).elements_per_slot, setup.mapping.grid.cells());
    ObjectNavEpisode episode = a.sampled.episodes[0];
    episode.object_category = "(nothing)";
    world.start(0, 0, episode, {});
    for (int32_t tick = 0; tick <= setup.fbe.spin_turns; ++tick) {
      world.simulate();
      world.decide();
    }
    int32_t free = 0;
    for (const uint8_t cell : world.table().slot(kMapOccupancy, 0))
      free += cell == static_cast<uint8_t>(MapCell::kFree);
    return static_cast<float>(free) * setup.mapping.grid.cell_m * setup.mapping.grid.cell_m;
  };
  Config fine = baseConfig();
  fine.batch_size = 1;
  Config coarse = fine;
  coarse.map_cell_m = 0.25f;
  const NavigationSetup setup = navigationSetupFor(coarse);
  EXPECT_FLOAT_EQ(setup.mapping.grid.cell_m, 0.25f);
  EXPECT_EQ(setup.mapping.grid.size, 128) << "the map still spans 32 m";
  EXPECT_EQ(setup.fbe.grid.size, 128);
  const float fine_area = free_area_after_spin(fine), coarse_area = free_area_after_spin(coarse);
  EXPECT_GT(fine_area, 4.0f) << "of the 14.7 m2 navigable";
  // The same floor seen at either resolution: about the same area, more at 0.25 m, where a cell
  // only partly seen counts whole.
  EXPECT_GT(coarse_area, fine_area * 0.9f);
  EXPECT_LT(coarse_area, fine_area * 1.6f);
  std::printf("free after the spin: %.2f m2 at 0.125 m, %.2f m2 at 0.25 m\n", fine_area,
              coarse_area);

  // Whole episodes: another map gives other paths, and the navigator still finds goals.
  const std::map<int64_t, EpisodeResult> base = evaluate(baseConfig());
  Config coarse_batch = baseConfig();
  coarse_batch.map_cell_m = 0.25f;
  const std::map<int64_t, EpisodeResult> other = evaluate(coarse_batch);
  ASSERT_EQ(other.size(), base.size());
  int32_t differs = 0;
  for (const auto& [id, r] : other) differs += r.steps != base.at(id).steps;
  EXPECT_GT(differs, 0);
  EXPECT_GT(count(other, &EpisodeResult::success_cow), 0);
}

TEST(ConfigTruth, CameraFieldsShapeTheImagesAndPlaceTheEye) {
  const testing::Apartment& a = apartment();
  // The depth of the bottom row's middle pixel right after starting at `yaw`.
  const auto bottom_depth = [&](const Config& config, float yaw) {
    const NavigationSetup setup = navigationSetupFor(config);
    OracleLocalizer oracle;
    NavigationWorld world(setup, [&](const std::string&) { return a.scene; }, oracle,
                          {"(nothing)"});
    EXPECT_EQ(world.table().info(kRgb.name).elements_per_slot,
              int64_t{config.camera.width} * config.camera.height * 3);
    ObjectNavEpisode episode = a.sampled.episodes[0];
    episode.object_category = "(nothing)";
    episode.start_yaw = yaw;
    world.start(0, 0, episode, {});
    world.simulate();
    const auto depth = world.table().slot(kDepth, 0);
    return depth[static_cast<size_t>((config.camera.height - 1) * config.camera.width +
                                     config.camera.width / 2)];
  };
  Config config = baseConfig();
  config.batch_size = 1;
  config.camera.width = 96;
  config.camera.height = 72;
  // The heading with the most open floor ahead, where the pixel sees the floor.
  float yaw = 0, eye = 0;
  for (int k = 0; k < 12; ++k) {
    const float y = degToRad(30.0f * static_cast<float>(k));
    const float d = bottom_depth(config, y);
    if (d > eye) yaw = y, eye = d;
  }
  // The floor seen by the bottom row's ray: eye height / tan(half the vertical field of view),
  // for the row's centre (half a pixel up from the edge).
  const auto floor_ahead = [](const Config& c) {
    const float half_h = std::tan(degToRad(c.camera.hfov_deg) / 2.0f) *
                         static_cast<float>(c.camera.height) / static_cast<float>(c.camera.width);
    const float row = half_h * (1.0f - 1.0f / static_cast<float>(c.camera.height));
    return c.agent.camera_height_m / row;
  };
  EXPECT_NEAR(eye, floor_ahead(config), 0.01f);
  config.agent.camera_height_m *= 0.5f;
  const float low = bottom_depth(config, yaw);
  EXPECT_NEAR(low, floor_ahead(config), 0.01f) << "half the eye height, half the distance";
  config.camera.hfov_deg = 60.0f;
  const float narrow = bottom_depth(config, yaw);
  EXPECT_NEAR(narrow, floor_ahead(config), 0.01f) << "a narrower view sees the floor farther";
  EXPECT_GT(narrow, low * 1.3f);
  EXPECT_FLOAT_EQ(navigationSetupFor(config).camera.hfov_rad, degToRad(60.0f));
}

// Whole-episode fields, on shorter episodes: each changes the results it should.
TEST(ConfigTruth, StepLimitSeedCollisionAndFailureThresholdChangeTheResults) {
  Config quick = baseConfig();
  quick.max_steps = 60;
  const std::map<int64_t, EpisodeResult> base = evaluate(quick);
  ASSERT_EQ(base.size(), 12u);
  for (const auto& [id, r] : base) {
    EXPECT_LE(r.steps, 60) << id;
    if (!r.stopped) {
      EXPECT_EQ(r.steps, 60) << id;
    }
  }
  const auto differing = [&](const std::map<int64_t, EpisodeResult>& other) {
    int32_t n = 0;
    for (const auto& [id, r] : other) n += !(r == base.at(id));
    return n;
  };
  EXPECT_EQ(differing(evaluate(quick)), 0) << "the same config gives the same results";

  // robothor-like has actuation noise: the seed draws it.
  ASSERT_EQ(quick.actuation_noise, ActuationNoise::kRobothor);
  Config reseeded = quick;
  reseeded.seed += 1;
  EXPECT_GT(differing(evaluate(reseeded)), 0);

  Config sliding = quick;
  ASSERT_EQ(sliding.collision, CollisionMode::kFail);
  sliding.collision = CollisionMode::kSlide;
  EXPECT_GT(differing(evaluate(sliding)), 0);

  // Above any real change of depth, every forward step is judged failed: dead reckoning stops.
  Config doubting = quick;
  doubting.failure_threshold_m = 9.0f;
  EXPECT_GT(differing(evaluate(doubting)), 0);
}

TEST(ConfigTruth, EachClipMethodUsesItsOwnThreshold) {
  LocalizerConfig config;
  config.gradcam_threshold = 0.2f;
  config.patch_threshold = 0.3f;
  config.lang_threshold = 0.4f;
  const std::pair<const char*, float> methods[] = {
      {"clip-gradcam", 0.2f}, {"clip-patch", 0.3f}, {"clip-lang", 0.4f}};
  for (const auto& [method, threshold] : methods) {
    config.method = method;
    EXPECT_FLOAT_EQ(clipLocalizerSettings(config).threshold, threshold) << method;
  }
  config.method = "clip-patch";
  config.prompts = "vg";
  EXPECT_EQ(clipLocalizerSettings(config).method, ClipMethod::kPatch);
  EXPECT_EQ(clipLocalizerSettings(config).prompts, nn::PromptSet::kVideoGame);
}

}  // namespace
}  // namespace cow
