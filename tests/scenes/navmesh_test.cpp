#include "scenes/navmesh.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <thread>
#include <vector>

#include "engine/error.hpp"
#include "tests/support/synthetic_scene.hpp"

namespace cow {
namespace {

using SceneBuilder = testing::SyntheticSceneBuilder;

constexpr float kRadius = 0.18f;

Scene openFloor() {
  SceneBuilder b;
  b.floor(0, 0, 6, 4);
  return b.build();
}

// A wall across x = 3 (0.1 m thick); with a door, the opening spans z in [1.5, 2.5].
Scene twoRoomsWithDoor() {
  SceneBuilder b;
  b.floor(0, 0, 6, 4);
  b.wall(2.95f, 0, 3.05f, 1.5f);
  b.wall(2.95f, 2.5f, 3.05f, 4);
  b.room(0, 0, 3, 4);
  b.room(3, 0, 6, 4);
  return b.build();
}

// A closed wall at x = 2.5: the left room (2.5 x 4) is cut off from the right one (3.5 x 4).
Scene twoRoomsNoDoor() {
  SceneBuilder b;
  b.floor(0, 0, 6, 4);
  b.wall(2.45f, 0, 2.55f, 4);
  b.room(0, 0, 2.5f, 4);
  b.room(2.5f, 0, 6, 4);
  return b.build();
}

float planar(Vec3f a, Vec3f b) { return std::hypot(a.x - b.x, a.z - b.z); }

// Shortest path from p around a disc (centre c, radius r) to the disc's tangent point in
// direction `exit_angle` (radians in the x/z plane): tangent segment plus arc.
float tangentAndArc(Vec2f p, Vec2f c, float r, float exit_angle) {
  const Vec2f d = p - c;
  const float dist = length(d);
  const float tangent = std::sqrt(dist * dist - r * r);
  const float touch = std::atan2(d.y, d.x) - std::acos(r / dist);  // the side facing the exit
  float arc = std::abs(exit_angle - touch);
  arc = std::min(arc, 2 * kPi - arc);
  return tangent + r * arc;
}

TEST(NavMesh, OpenFloorIsOneIslandEroded) {
  const NavMesh mesh = NavMesh::build(openFloor());
  const float e = mesh.erosionRadius();
  EXPECT_GE(e, kRadius);
  EXPECT_LT(e, kRadius + mesh.params().cell_size);
  ASSERT_EQ(mesh.islandCount(), 1);
  EXPECT_EQ(mesh.largestIsland(), 0);
  // Recast erodes whole cells: the exact figure for the cells kept, and close to the ideal one.
  EXPECT_NEAR(mesh.navigableArea(), (6 - 2 * e) * (4 - 2 * e), 0.01f * 20.0f);
  EXPECT_NEAR(mesh.navigableArea(), (6 - 2 * kRadius) * (4 - 2 * kRadius), 0.03f * 20.5f);
  EXPECT_FLOAT_EQ(mesh.islandArea(0), mesh.navigableArea());
  EXPECT_GT(mesh.polygonCount(), 0);
}

TEST(NavMesh, SnapAndNavigable) {
  const NavMesh mesh = NavMesh::build(openFloor());
  NavQuery query(mesh);
  const auto centre = query.snap({3, 0.3f, 2});
  ASSERT_TRUE(centre.has_value());
  EXPECT_NEAR(centre->x, 3, 1e-4);
  EXPECT_NEAR(centre->z, 2, 1e-4);
  EXPECT_NEAR(centre->y, 0, 0.01);  // the navmesh lies on the floor, not a cell above it
  EXPECT_TRUE(query.isNavigable({3, 0, 2}));
  EXPECT_FALSE(query.isNavigable({3, 0.8f, 2}));  // above the tolerance
  EXPECT_FALSE(query.isNavigable({0.1f, 0, 2}));  // within the radius of the floor's edge
  // A point just outside the mesh snaps onto its border.
  const auto border = query.snap({0.05f, 0, 2});
  ASSERT_TRUE(border.has_value());
  EXPECT_NEAR(border->x, mesh.erosionRadius(), 0.02);
  EXPECT_FALSE(query.snap({20, 0, 20}).has_value());
  EXPECT_EQ(query.islandOf({3, 0, 2}), 0);
  EXPECT_EQ(query.islandOf({20, 0, 20}), -1);
}

TEST(NavMesh, StraightGeodesicIsEuclidean) {
  const NavMesh mesh = NavMesh::build(openFloor());
  NavQuery query(mesh);
  std::vector<Vec3f> path;
  const Vec3f a{1, 0, 1}, b{5, 0, 3};
  const float d = query.geodesicDistance(a, b, &path);
  EXPECT_NEAR(d, std::sqrt(20.0f), 0.01f);
  ASSERT_EQ(path.size(), 2u);
  EXPECT_NEAR(planar(path.front(), a), 0, 1e-3);
  EXPECT_NEAR(planar(path.back(), b), 0, 1e-3);
  EXPECT_NEAR(query.geodesicDistance(a, a), 0, 1e-5);
  // Either end off the mesh.
  EXPECT_EQ(query.geodesicDistance(a, {30, 0, 30}, &path), kUnreachable);
  EXPECT_TRUE(path.empty());
}

TEST(NavMesh, NearestOfSeveralGoals) {
  const NavMesh mesh = NavMesh::build(twoRoomsWithDoor());
  NavQuery query(mesh);
  const Vec3f a{1.5f, 0, 0.5f};
  // Behind the wall but close in a straight line, and farther away on a's side of it.
  const std::vector<Vec3f> goals{{3.5f, 0, 0.5f}, {1.5f, 0, 3.5f}, {40, 0, 40}};
  const float behind = query.geodesicDistance(a, goals[0]);
  const float same_side = query.geodesicDistance(a, goals[1]);
  EXPECT_NEAR(same_side, 3.0f, 0.01f);
  EXPECT_GT(behind, same_side);
  EXPECT_FLOAT_EQ(query.geodesicDistanceToAny(a, goals), same_side);
  EXPECT_FLOAT_EQ(query.geodesicDistanceToAny(a, std::span(goals).first(1)), behind);
  EXPECT_EQ(query.geodesicDistanceToAny(a, std::span(goals).last(1)), kUnreachable);
  EXPECT_EQ(query.geodesicDistanceToAny(a, {}), kUnreachable);
}

TEST(NavMesh, FloorWoundDownwardStillWalkable) {
  Scene scene = openFloor();
  for (auto& t : scene.mesh.triangles) std::swap(t[1], t[2]);
  const NavMesh mesh = NavMesh::build(scene);
  EXPECT_NEAR(mesh.navigableArea(), NavMesh::build(openFloor()).navigableArea(), 1e-3f);
  NavMeshParams any_surface;
  any_surface.floor_only = false;  // Recast's rule: only upward faces
  EXPECT_THROW(NavMesh::build(scene, any_surface), Error);
}

TEST(NavMesh, ThickFloorSlabSurfaceHeight) {
  SceneBuilder b;
  // A 12 cm slab, not a whole number of cells: the navmesh still lies on its top.
  b.box("floor", {0, -0.12f, 0}, {6, 0, 4});
  const NavMesh mesh = NavMesh::build(b.build());
  EXPECT_EQ(mesh.islandCount(), 1);
  NavQuery query(mesh);
  const auto p = query.snap({3, 0.2f, 2});
  ASSERT_TRUE(p.has_value());
  EXPECT_NEAR(p->y, 0, 0.005f);
  EXPECT_FALSE(query.isNavigable({3, -0.12f, 2}, 0.05f));  // nothing under the slab
}

TEST(NavMesh, DoorJoinsRooms) {
  const NavMesh mesh = NavMesh::build(twoRoomsWithDoor());
  const float e = mesh.erosionRadius();
  ASSERT_EQ(mesh.islandCount(), 1);
  NavQuery query(mesh);
  const Vec3f a{1.5f, 0, 0.5f}, b{4.5f, 0, 0.5f};
  std::vector<Vec3f> path;
  const float d = query.geodesicDistance(a, b, &path);
  EXPECT_GE(d, planar(a, b));
  // By hand: tangent to the disc of radius e around the door post's corner (2.95, 1.5), along
  // the post's end at z = 1.5 + e, and symmetrically down to b.
  const float by_hand =
      2 * tangentAndArc({1.5f, 0.5f}, {2.95f, 1.5f}, e, kPi / 2) + (3.05f - 2.95f);
  EXPECT_NEAR(d, by_hand, 0.05f);
  // The path goes through the door opening.
  bool through_door = false;
  for (const Vec3f& p : path)
    through_door = through_door || (p.z > 1.5f + 0.15f && p.z < 2.5f && std::abs(p.x - 3) < 0.4f);
  EXPECT_TRUE(through_door);
  EXPECT_NEAR(planar(path.front(), a), 0, 1e-3);
  EXPECT_NEAR(planar(path.back(), b), 0, 1e-3);

  const RoomsReachability rooms = roomsReachable(twoRoomsWithDoor(), mesh);
  ASSERT_EQ(rooms.rooms.size(), 2u);
  EXPECT_TRUE(rooms.allReachable());
  EXPECT_EQ(rooms.common_island, 0);
}

TEST(NavMesh, ClosedWallSplitsIslands) {
  const Scene scene = twoRoomsNoDoor();
  const NavMesh mesh = NavMesh::build(scene);
  const float e = mesh.erosionRadius();
  ASSERT_EQ(mesh.islandCount(), 2);
  NavQuery query(mesh);
  const Vec3f left{1.2f, 0, 2}, right{4.2f, 0, 2};
  const int32_t left_island = query.islandOf(left);
  const int32_t right_island = query.islandOf(right);
  EXPECT_NE(left_island, right_island);
  EXPECT_EQ(right_island, mesh.largestIsland());  // the larger room
  // A face that falls on a cell boundary may take the next cell too (float rounding): allow
  // one strip of cells along the wall.
  const float strip = mesh.params().cell_size * (4 - 2 * e);
  EXPECT_NEAR(mesh.islandArea(left_island), (2.45f - 2 * e) * (4 - 2 * e), strip + 0.01f);
  EXPECT_NEAR(mesh.islandArea(right_island), (6 - 2.55f - 2 * e) * (4 - 2 * e), strip + 0.01f);
  std::vector<Vec3f> path{{1, 2, 3}};
  EXPECT_EQ(query.geodesicDistance(left, right, &path), kUnreachable);
  EXPECT_TRUE(path.empty());
  EXPECT_TRUE(std::isfinite(query.geodesicDistance(left, {0.5f, 0, 3.5f})));

  const RoomsReachability rooms = roomsReachable(scene, mesh);
  ASSERT_EQ(rooms.rooms.size(), 2u);
  EXPECT_FALSE(rooms.allReachable());
  EXPECT_EQ(rooms.common_island, right_island);
  EXPECT_EQ(rooms.rooms[0].room, 0);
  EXPECT_FALSE(rooms.rooms[0].reachable);
  EXPECT_EQ(rooms.rooms[0].island, left_island);
  EXPECT_TRUE(rooms.rooms[1].reachable);
  EXPECT_EQ(rooms.rooms[1].island, right_island);
  // Sampled on a 0.1 m grid: within a row of samples of the eroded room.
  EXPECT_NEAR(rooms.rooms[0].navigable_area, mesh.islandArea(left_island), 0.4f);
}

TEST(NavMesh, BoxObstacleIsErodedByRadius) {
  SceneBuilder b;
  b.floor(0, 0, 6, 4);
  // Taller than the agent's head room below it would need: its inside is a closed pocket.
  b.box("", {2.5f, 0, 1.5f}, {3.5f, 1.0f, 2.5f});
  const NavMesh mesh = NavMesh::build(b.build());
  EXPECT_EQ(mesh.islandCount(), 1);
  NavQuery query(mesh);
  EXPECT_FALSE(query.isNavigable({2.5f - 0.10f, 0, 2}));
  EXPECT_FALSE(query.isNavigable({2.5f - (kRadius - 0.01f), 0, 2}));
  EXPECT_FALSE(query.isNavigable({3.5f + (kRadius - 0.01f), 0, 2}));
  EXPECT_FALSE(query.isNavigable({3, 0, 2.5f + (kRadius - 0.01f)}));
  EXPECT_FALSE(query.isNavigable({3, 0, 2}));  // inside the box
  EXPECT_TRUE(query.isNavigable({2.5f - 0.3f, 0, 2}));
  EXPECT_TRUE(query.isNavigable({3, 0, 2.5f + 0.3f}));
  const float e = mesh.erosionRadius();
  const float hole = (1 + 2 * e) * (1 + 2 * e);  // within the cells lost at the corners
  EXPECT_NEAR(mesh.navigableArea(), (6 - 2 * e) * (4 - 2 * e) - hole, 0.15f);
}

TEST(NavMesh, LowTableBlocksTheAgent) {
  SceneBuilder b;
  b.floor(0, 0, 6, 4);
  // A table top 0.72 m above the floor on thin legs: no head room under it for 0.88 m.
  b.box("table", {2.5f, 0.70f, 1.5f}, {3.5f, 0.75f, 2.5f});
  b.box("table", {2.5f, 0, 1.5f}, {2.55f, 0.70f, 1.55f});
  const NavMesh mesh = NavMesh::build(b.build());
  NavQuery query(mesh);
  EXPECT_FALSE(query.isNavigable({3, 0, 2}));
  EXPECT_FALSE(query.isNavigable({3, 0.75f, 2}, 0.1f));  // nor on its top
  EXPECT_TRUE(query.isNavigable({2, 0, 2}));
  EXPECT_EQ(mesh.islandCount(), 1);
}

TEST(NavMesh, CeilingIsExcluded) {
  const float open_area = NavMesh::build(openFloor()).navigableArea();
  SceneBuilder with_ceiling;
  with_ceiling.floor(0, 0, 6, 4);
  // Lower than the agent: it would block everything if it took part.
  with_ceiling.ceiling(0, 0, 6, 4, 0.5f, "ceiling");
  const NavMesh mesh = NavMesh::build(with_ceiling.build());
  EXPECT_EQ(mesh.islandCount(), 1);
  EXPECT_NEAR(mesh.navigableArea(), open_area, 1e-3f * open_area);

  SceneBuilder with_slab;
  with_slab.floor(0, 0, 6, 4);
  with_slab.ceiling(0, 0, 6, 4, 0.5f, "wall");
  EXPECT_THROW(NavMesh::build(with_slab.build()), Error);
}

TEST(NavMesh, RandomPointsAreNavigableAndDeterministic) {
  const NavMesh mesh = NavMesh::build(twoRoomsNoDoor());
  ASSERT_EQ(mesh.islandCount(), 2);
  NavQuery query(mesh);
  const auto draw = [&](uint32_t seed, int32_t island, int n) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<float> uniform(0.0f, 1.0f);
    std::vector<Vec3f> points;
    for (int i = 0; i < n; ++i) {
      const auto p = query.randomPoint([&] { return uniform(rng); }, island);
      EXPECT_TRUE(p.has_value());
      if (p) points.push_back(*p);
    }
    return points;
  };
  constexpr int kDraws = 2000;
  const std::vector<Vec3f> any = draw(7, kAnyIsland, kDraws);
  ASSERT_EQ(any.size(), static_cast<size_t>(kDraws));
  int on_small = 0;
  for (const Vec3f& p : any) {
    ASSERT_TRUE(query.isNavigable(p, 0.01f)) << p.x << " " << p.z;
    on_small += query.islandOf(p) == 1 ? 1 : 0;
  }
  // Area-weighted: the small island's share of the draws is its share of the area.
  const float share = mesh.islandArea(1) / mesh.navigableArea();
  EXPECT_NEAR(static_cast<float>(on_small) / kDraws, share, 0.04f);

  const std::vector<Vec3f> again = draw(7, kAnyIsland, kDraws);
  for (int i = 0; i < kDraws; ++i) {
    EXPECT_EQ(any[i].x, again[i].x);
    EXPECT_EQ(any[i].y, again[i].y);
    EXPECT_EQ(any[i].z, again[i].z);
  }
  for (const Vec3f& p : draw(11, 1, 200)) EXPECT_EQ(query.islandOf(p), 1);

  // Uniform within an island: about half of island 0's points lie left of its middle.
  const float mid = (2.55f + 6) / 2;
  int left = 0;
  const std::vector<Vec3f> big = draw(3, 0, kDraws);
  for (const Vec3f& p : big) left += p.x < mid ? 1 : 0;
  EXPECT_NEAR(static_cast<float>(left) / kDraws, 0.5f, 0.04f);

  // The corners of the draws' range stay on the mesh.
  for (const float u : {0.0f, 0.999999f, 1.0f}) {
    const auto p = query.pointFromUniforms(u, u, u, 0);
    ASSERT_TRUE(p.has_value());
    EXPECT_TRUE(query.isNavigable(*p, 0.01f));
  }
}

TEST(NavMesh, MoveIntoWallStopsAtRadius) {
  const NavMesh mesh = NavMesh::build(twoRoomsNoDoor());
  const float e = mesh.erosionRadius();
  NavQuery query(mesh);
  const NavQuery::Move blocked = query.moveAlongSurface({1.5f, 0, 1}, {3.5f, 0, 1});
  EXPECT_TRUE(blocked.collided);
  EXPECT_NEAR(blocked.position.x, 2.45f - e, 0.02f);
  EXPECT_LE(blocked.position.x, 2.45f - kRadius);
  EXPECT_NEAR(blocked.position.z, 1, 0.01f);
  EXPECT_NEAR(blocked.position.y, 0, 0.01f);

  const NavQuery::Move free_move = query.moveAlongSurface({1, 0, 1}, {1.25f, 0, 1});
  EXPECT_FALSE(free_move.collided);
  EXPECT_NEAR(free_move.position.x, 1.25f, 1e-3);
  EXPECT_NEAR(free_move.position.z, 1, 1e-3);

  // At an angle, the agent slides along the wall.
  const NavQuery::Move slide = query.moveAlongSurface({2.0f, 0, 1}, {2.6f, 0, 1.6f});
  EXPECT_TRUE(slide.collided);
  EXPECT_NEAR(slide.position.x, 2.45f - e, 0.02f);
  EXPECT_NEAR(slide.position.z, 1.6f, 0.02f);

  const NavQuery::Move off = query.moveAlongSurface({20, 0, 20}, {21, 0, 20});
  EXPECT_TRUE(off.collided);
  EXPECT_EQ(off.position.x, 20);
}

TEST(NavMesh, QueriesPerThreadAgree) {
  const NavMesh mesh = NavMesh::build(twoRoomsWithDoor());
  const Vec3f a{0.5f, 0, 3.5f}, b{5.5f, 0, 0.5f};
  const float expected = NavQuery(mesh).geodesicDistance(a, b);
  ASSERT_TRUE(std::isfinite(expected));
  std::vector<float> results(4, 0);
  std::vector<std::thread> threads;
  for (size_t t = 0; t < results.size(); ++t) {
    threads.emplace_back([&, t] {
      NavQuery query(mesh);
      float d = 0;
      for (int i = 0; i < 200; ++i) d = std::max(d, query.geodesicDistance(a, b));
      results[t] = d;
    });
  }
  for (std::thread& t : threads) t.join();
  for (const float d : results) EXPECT_EQ(d, expected);
}

TEST(NavMesh, BadInputRaisesError) {
  SceneBuilder walls_only;
  walls_only.wall(0, 0, 1, 1);
  EXPECT_THROW(NavMesh::build(walls_only.build()), Error);

  Scene broken = openFloor();
  broken.mesh.triangles[0][1] = 999;
  EXPECT_THROW(NavMesh::build(broken), Error);

  Scene mismatched = openFloor();
  mismatched.mesh.triangle_instance.pop_back();
  EXPECT_THROW(NavMesh::build(mismatched), Error);

  NavMeshParams bad;
  bad.cell_size = 0;
  EXPECT_THROW(NavMesh::build(openFloor(), bad), Error);
}

// A 16 x 12 m flat with a 4 x 3 grid of rooms, doors between neighbours and furniture boxes.
TEST(NavMesh, HouseBuildsQuickly) {
  SceneBuilder b;
  b.floor(0, 0, 16, 12);
  for (int i = 0; i <= 4; ++i) {
    const float x = 4.0f * i;
    for (int j = 0; j < 3; ++j) {
      const float z = 4.0f * j;
      if (i == 0 || i == 4) {
        b.wall(x - 0.05f, z, x + 0.05f, z + 4);
      } else {
        b.wall(x - 0.05f, z, x + 0.05f, z + 1.5f);
        b.wall(x - 0.05f, z + 2.4f, x + 0.05f, z + 4);
      }
    }
  }
  for (int j = 0; j <= 3; ++j) {
    const float z = 4.0f * j;
    for (int i = 0; i < 4; ++i) {
      const float x = 4.0f * i;
      if (j == 0 || j == 3) {
        b.wall(x, z - 0.05f, x + 4, z + 0.05f);
      } else {
        b.wall(x, z - 0.05f, x + 1.5f, z + 0.05f);
        b.wall(x + 2.4f, z - 0.05f, x + 4, z + 0.05f);
      }
    }
  }
  for (int i = 0; i < 4; ++i) {
    for (int j = 0; j < 3; ++j) {
      b.room(4.0f * i, 4.0f * j, 4.0f * (i + 1), 4.0f * (j + 1));
      b.box("bed", {4.0f * i + 1.4f, 0, 4.0f * j + 1.4f}, {4.0f * i + 2.6f, 0.5f, 4.0f * j + 2.6f});
    }
  }
  const Scene scene = b.build();
  const NavMesh mesh = NavMesh::build(scene);
  RecordProperty("build_seconds", std::to_string(mesh.buildSeconds()));
  EXPECT_LT(mesh.buildSeconds(), 2.0);
  EXPECT_EQ(mesh.islandCount(), 1);
  EXPECT_TRUE(roomsReachable(scene, mesh).allReachable());
  NavQuery query(mesh);
  // Corner room to corner room: at least the Manhattan walk through the doors' centres.
  const float d = query.geodesicDistance({1, 0, 3.5f}, {15, 0, 11});
  EXPECT_GE(d, std::hypot(14.0f, 7.5f));
  EXPECT_LT(d, 14.0f + 7.5f + 2.0f);
}

}  // namespace
}  // namespace cow
