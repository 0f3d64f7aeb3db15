// The whole navigation loop on a generated house: frontier exploration with the oracle
// localizer finds goals two rooms away from the start.
#include "run/world.hpp"

#include <gtest/gtest.h>

#include <cstdio>
#include <deque>
#include <map>
#include <memory>
#include <optional>
#include <vector>

#include "components/actuation.hpp"
#include "components/observation.hpp"
#include "engine/error.hpp"
#include "io/episodes.hpp"
#include "scenes/categories.hpp"
#include "scenes/house_generator.hpp"
#include "scenes/scene_builder.hpp"
#include "systems/failure_check.hpp"
#include "systems/localize/oracle.hpp"
#include "tests/support/test_support.hpp"

namespace cow {
namespace {

int32_t roomAt(const Scene& scene, Vec3f p) {
  for (size_t r = 0; r < scene.rooms.size(); ++r) {
    const std::vector<Vec2f>& poly = scene.rooms[r].polygon;
    bool inside = false;  // even-odd rule
    for (size_t i = 0, j = poly.size() - 1; i < poly.size(); j = i++) {
      if ((poly[i].y > p.z) != (poly[j].y > p.z) &&
          p.x < (poly[j].x - poly[i].x) * (p.z - poly[i].y) / (poly[j].y - poly[i].y) + poly[i].x)
        inside = !inside;
    }
    if (inside) return static_cast<int32_t>(r);
  }
  return -1;
}

// Doors passed on the way from room `from` to every room (breadth first over the walls' doors).
std::vector<int32_t> roomDistances(const HouseSpec& spec, int32_t from) {
  std::vector<int32_t> distance(spec.rooms.size(), -1);
  std::deque<int32_t> queue{from};
  distance[static_cast<size_t>(from)] = 0;
  while (!queue.empty()) {
    const int32_t r = queue.front();
    queue.pop_front();
    for (const HouseWall& w : spec.walls) {
      if (w.doors.empty() || w.rooms[0] < 0 || w.rooms[1] < 0) continue;
      for (int k = 0; k < 2; ++k) {
        if (w.rooms[k] != r) continue;
        const int32_t next = w.rooms[1 - k];
        if (distance[static_cast<size_t>(next)] >= 0) continue;
        distance[static_cast<size_t>(next)] = distance[static_cast<size_t>(r)] + 1;
        queue.push_back(next);
      }
    }
  }
  return distance;
}

TEST(NavigationWorld, OracleFbeFindsAGoalTwoRoomsAway) {
  const Catalog catalog = testing::testCatalog();
  const HouseSpec spec = generateHouse(catalog, CategoryTable::load(), "habitat-like", "val", 1);
  std::unique_ptr<LoadedHouse> house = prepareHouse("house", buildScene(spec, catalog), {});
  const Scene& scene = house->scene;

  const VisibilityFn visible = visibilityByRays(
      [&](Vec3f o, Vec3f d, float t_max) { return firstHitInstance(*house->render, o, d, t_max); });
  const SampledEpisodes sampled = sampleEpisodes(scene, *house->navmesh, "house",
                                                 presetCategories("habitat-like"), visible, 60, 5);
  // The first five episodes (in id order) whose every goal instance is at least two doors away.
  std::vector<ObjectNavEpisode> far;
  for (const ObjectNavEpisode& e : sampled.episodes) {
    const int32_t start_room = roomAt(scene, e.start_position);
    if (start_room < 0) continue;
    const std::vector<int32_t> doors = roomDistances(spec, start_room);
    bool all_far = true;
    for (const ObjectGoal& g : sampled.goals_by_category.at(goalsKey("house", e.object_category))) {
      const int32_t room = scene.instances[static_cast<size_t>(g.object_id - 1)].room;
      all_far = all_far && room >= 0 && doors[static_cast<size_t>(room)] >= 2;
    }
    if (all_far) far.push_back(e);
    if (far.size() == 5) break;
  }
  ASSERT_EQ(far.size(), 5u) << "too few episodes with their goal two rooms away";

  Config config = presetConfig("habitat-like");
  config.batch_size = 5;
  const NavigationSetup setup = navigationSetupFor(config);
  int32_t loads = 0;
  const HouseLoader loader = [&](const std::string&) {
    ++loads;
    return house->scene;
  };
  OracleLocalizer oracle;
  NavigationWorld world(setup, loader, oracle, setup.config.categories);
  for (int32_t slot = 0; slot < 5; ++slot) {
    const ObjectNavEpisode& e = far[static_cast<size_t>(slot)];
    world.start(slot, slot, e, sampled.goals_by_category.at(goalsKey("house", e.object_category)));
  }
  std::vector<EpisodeResult> results;
  for (int32_t tick = 0; tick <= setup.config.max_steps + 1 && results.size() < 5; ++tick) {
    world.simulate();
    for (int32_t slot = 0; slot < 5; ++slot)
      if (world.ended(slot)) results.push_back(world.finish(slot));
    world.decide();
  }
  ASSERT_EQ(results.size(), 5u) << "every episode ends by STOP or the step limit";
  EXPECT_EQ(loads, 1) << "the house is loaded once";
  // The oracle navigator succeeds on about 70% of the built-in benchmark's episodes: a majority
  // of these far ones must succeed.
  int32_t successes = 0;
  for (const EpisodeResult& r : results) {
    const ObjectNavEpisode& e = far[static_cast<size_t>(r.index)];
    // No shortcut through walls: the walk plus what is left of the way covers the start
    // distance (the triangle inequality of geodesics; 5 cm for the navmesh's corners).
    EXPECT_GE(r.path_length + r.distance_to_goal, e.geodesic_distance - 0.05f) << toJsonLine(r);
    if (r.success_habitat) {
      ++successes;
      EXPECT_TRUE(r.stopped) << toJsonLine(r);
      EXPECT_GT(r.spl, 0.0f) << toJsonLine(r);
    }
  }
  EXPECT_GE(successes, 3);
  for (const EpisodeResult& r : results) std::printf("%s\n", toJsonLine(r).c_str());
}

// A batch whose table could not fit in this machine's memory is refused with the estimate before
// any column is allocated (at about 1 MB a slot, a million slots would need a terabyte).
TEST(NavigationWorld, ABatchBeyondTheMachinesMemoryIsRefusedUpFront) {
  Config config = presetConfig("robothor-like");
  config.batch_size = 1 << 20;
  OracleLocalizer oracle;
  std::string what;
  try {
    NavigationWorld world(
        navigationSetupFor(config), [](const std::string&) { return Scene{}; }, oracle,
        config.categories);
    ADD_FAILURE() << "a million slots were allocated";
  } catch (const Error& e) {
    what = e.what();
  }
  EXPECT_EQ(what.rfind("batch_size: 1048576 slots need ", 0), 0u) << what;
  EXPECT_NE(what.find(" GB for the agent table ("), std::string::npos) << what;
  // A batch that fits is built as before, with the table the refusal counted.
  config.batch_size = 64;
  NavigationWorld world(
      navigationSetupFor(config), [](const std::string&) { return Scene{}; }, oracle,
      config.categories);
  EXPECT_EQ(world.capacity(), 64);
  char per_slot[64];
  std::snprintf(per_slot, sizeof per_slot, " (%.2f MB a slot); this machine has ",
                static_cast<double>(world.table().bytesPerSlot()) / 1e6);
  EXPECT_NE(what.find(per_slot), std::string::npos) << what << " against" << per_slot;
  EXPECT_GT(world.table().bytesPerSlot(), 500'000);
}

// Who reads colour decides the columns: every slot (kRgbWanted 1 at start), the marked slots
// (0 until observeRgb), or no one (no kRgb, and observeRgb is refused in one line).
TEST(NavigationWorld, ColourGoesWhereItIsRead) {
  Config config = presetConfig("robothor-like");
  config.batch_size = 2;
  OracleLocalizer oracle;
  const auto worldFor = [&](RgbReaders readers) {
    NavigationSetup setup = navigationSetupFor(config);
    setup.rgb_readers = readers;
    return std::make_unique<NavigationWorld>(
        setup, [](const std::string&) { return Scene{}; }, oracle, config.categories);
  };
  const std::unique_ptr<NavigationWorld> none = worldFor(RgbReaders::kNone);
  EXPECT_FALSE(none->table().has(kRgb.name));
  EXPECT_EQ(testing::errorOf([&] { none->observeRgb(0); }),
            "rgb: the world was made with no reader of colour (RgbReaders::kNone)");
  const std::unique_ptr<NavigationWorld> marked = worldFor(RgbReaders::kMarkedSlots);
  ASSERT_TRUE(marked->table().has(kRgb.name));
  marked->observeRgb(1);
  EXPECT_EQ(marked->table().get(kRgbWanted)[1], 1);
  EXPECT_EQ(worldFor(RgbReaders::kEverySlot)->table().bytesPerSlot(),
            marked->table().bytesPerSlot());
}

// failure_check's previous frame is kept only where depth noise changes the frame after
// render (habitat-like); without it (robothor-like) render measures the change as it replaces
// the frame, and a slot is the frame's 200 kB smaller.
TEST(NavigationWorld, ThePreviousFrameIsKeptOnlyWhereNoiseChangesDepthAfterRender) {
  OracleLocalizer oracle;
  const auto worldFor = [&](Config config) {
    config.batch_size = 2;
    NavigationSetup setup = navigationSetupFor(config);
    setup.rgb_readers = RgbReaders::kNone;
    return std::make_unique<NavigationWorld>(
        setup, [](const std::string&) { return Scene{}; }, oracle, config.categories);
  };
  Config noisy = presetConfig("habitat-like");
  ASSERT_TRUE(noisy.sensor_noise.depth);
  Config clean = noisy;
  clean.sensor_noise.depth = false;
  const std::unique_ptr<NavigationWorld> kept = worldFor(noisy), measured = worldFor(clean);
  EXPECT_TRUE(kept->table().has(kPreviousDisparity.name));
  EXPECT_FALSE(kept->table().has(kPreviousDepth.name));
  EXPECT_FALSE(kept->table().has(kDepthChange.name));
  EXPECT_FALSE(measured->table().has(kPreviousDisparity.name));
  EXPECT_FALSE(measured->table().has(kPreviousDepth.name));
  EXPECT_TRUE(measured->table().has(kDepthChange.name));
  EXPECT_EQ(kept->table().bytesPerSlot() - measured->table().bytesPerSlot(),
            224 * 224 * sizeof(uint16_t) - 56 * sizeof(DepthChange));
  EXPECT_LT(measured->table().bytesPerSlot(), 1'000'000);
  EXPECT_LT(kept->table().bytesPerSlot(), 1'000'000);
}

}  // namespace
}  // namespace cow
