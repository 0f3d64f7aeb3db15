// Generated houses work for navigation: built from their specs with the real catalog models,
// every room is reachable on one navmesh island.
#include <string>

#include <gtest/gtest.h>

#include "scenes/catalog.hpp"
#include "scenes/categories.hpp"
#include "scenes/house_generator.hpp"
#include "scenes/navmesh.hpp"
#include "scenes/scene_builder.hpp"
#include "tests/support/test_support.hpp"

namespace cow {
namespace {

using testing::testCatalog;

class GeneratedHouseTest : public ::testing::TestWithParam<std::string> {};

TEST_P(GeneratedHouseTest, EveryRoomReachableOnOneIsland) {
  const Catalog catalog = testCatalog();
  const CategoryTable table = CategoryTable::load();
  for (int32_t index = 0; index < 4; ++index) {
    const HouseSpec spec = generateHouse(catalog, table, GetParam(), "val", index);
    const Scene scene = buildScene(spec, catalog);
    const NavMesh navmesh = NavMesh::build(scene);
    const RoomsReachability reach = roomsReachable(scene, navmesh);
    ASSERT_EQ(reach.rooms.size(), scene.rooms.size());
    for (const RoomReachability& room : reach.rooms)
      EXPECT_TRUE(room.reachable) << spec.name() << ": room " << room.room << " ("
                                  << scene.rooms[static_cast<size_t>(room.room)].type
                                  << ") is not reachable, " << room.navigable_area
                                  << " m2 navigable inside it";
    // The agent can go anywhere it can stand: one island holds nearly all the navigable area.
    EXPECT_GT(navmesh.islandArea(navmesh.largestIsland()), 0.9f * navmesh.navigableArea())
        << spec.name();
  }
}

INSTANTIATE_TEST_SUITE_P(Presets, GeneratedHouseTest,
                         ::testing::Values("habitat-like", "robothor-like"), [](const auto& info) {
                           std::string name = info.param;
                           for (char& c : name)
                             if (c == '-') c = '_';
                           return name;
                         });

}  // namespace
}  // namespace cow
