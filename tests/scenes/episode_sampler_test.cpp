// The episode sampler on a hand-made floor split by a closed wall, with stand-in goals (boxes
// without triangles, so the navmesh is just the two rooms), and visibility by rays against a
// scripted first-hit function.
#include <cmath>
#include <vector>

#include <gtest/gtest.h>

#include "scenes/episodes.hpp"
#include "scenes/navmesh.hpp"
#include "tests/support/synthetic_scene.hpp"

namespace cow {
namespace {

// A 6 m x 4 m floor with a closed wall at x = 2.5: the left room is cut off from the right.
// Instances: 1 floor, 2 wall, 3 a chair in the right room, 4 a bed in the left room.
Scene twoRoomsWithGoals() {
  testing::SyntheticSceneBuilder b;
  b.floor(0, 0, 6, 4);
  b.wall(2.45f, 0, 2.55f, 4);
  // Off the 0.1 m grid, so that no candidate lies exactly 1 m from a box.
  b.marker("chair", {4.83f, 0, 1.83f}, {5.17f, 0.8f, 2.17f});
  b.marker("bed", {0.83f, 0, 1.83f}, {1.17f, 0.5f, 2.17f});
  return b.build("two_rooms");
}

// Only eyes in the right room see anything.
bool seenFromRightRoom(Vec3f eye, const Instance&) { return eye.x > 2.5f; }

float footprintDistance(const Aabb& box, Vec3f p) {
  const float dx = std::max({box.lo.x - p.x, 0.0f, p.x - box.hi.x});
  const float dz = std::max({box.lo.z - p.z, 0.0f, p.z - box.hi.z});
  return std::hypot(dx, dz);
}

const std::vector<std::string_view> kCategories = {"chair", "bed", "sofa"};

class EpisodeSamplerTest : public ::testing::Test {
 protected:
  Scene scene_ = twoRoomsWithGoals();
  NavMesh navmesh_ = NavMesh::build(scene_);
};

TEST_F(EpisodeSamplerTest, GoalsAreTheVisibleInstancesOfPresentCategories) {
  const SampledEpisodes out =
      sampleEpisodes(scene_, navmesh_, "two_rooms", kCategories, seenFromRightRoom, 0, 1);
  EXPECT_TRUE(out.episodes.empty());
  // The bed is seen from nowhere, the sofa is not in the house.
  EXPECT_EQ(out.rejected.goals_without_view, 1);
  ASSERT_EQ(out.goals_by_category.size(), 1u);
  const std::vector<ObjectGoal>& chairs = out.goals_by_category.at("two_rooms_chair");
  ASSERT_EQ(chairs.size(), 1u);
  EXPECT_EQ(chairs[0].object_id, 3);
  EXPECT_EQ(chairs[0].object_category, "chair");
  EXPECT_FLOAT_EQ(chairs[0].position.x, 5.0f);
  EXPECT_FLOAT_EQ(chairs[0].position.y, 0.4f);
  EXPECT_FLOAT_EQ(chairs[0].position.z, 2.0f);
}

TEST_F(EpisodeSamplerTest, ViewPointsAreTheNavigableGridPointsWithin1m) {
  const auto always = [](Vec3f, const Instance&) { return true; };
  const SampledEpisodes out = sampleEpisodes(scene_, navmesh_, "h", kCategories, always, 0, 1);
  const Aabb& box = scene_.instances[2].bounds;
  const std::vector<Vec3f>& views = out.goals_by_category.at("h_chair").at(0).view_points;
  NavQuery query(navmesh_);
  for (const Vec3f& p : views) {
    EXPECT_LE(footprintDistance(box, p), 1.0f + 1e-5f) << p.x << " " << p.z;
    EXPECT_TRUE(query.isNavigable(p, 0.05f)) << p.x << " " << p.z;
    // On the 0.1 m grid offset by a quarter step.
    EXPECT_NEAR(p.x * 10 - 0.25f, std::round(p.x * 10 - 0.25f), 1e-3f);
    EXPECT_NEAR(p.z * 10 - 0.25f, std::round(p.z * 10 - 0.25f), 1e-3f);
  }
  // Every grid point within 1 m of the box and clearly inside the eroded room (x < 5.7 m:
  // 0.3 m from the outer edge, more than the 0.2 m erosion plus a cell) is a view point.
  int32_t expected_inside = 0, found_inside = 0;
  for (int ix = 30; ix <= 56; ++ix) {
    for (int iz = 0; iz <= 40; ++iz) {
      const Vec3f p{(ix + 0.25f) * 0.1f, 0, (iz + 0.25f) * 0.1f};
      if (footprintDistance(box, p) > 1.0f) continue;
      ++expected_inside;
      for (const Vec3f& v : views)
        if (std::abs(v.x - p.x) < 1e-3f && std::abs(v.z - p.z) < 1e-3f) ++found_inside;
    }
  }
  // The rounded 2.34 m square holds ~462 grid points; about an eighth lies beyond x = 5.7 m.
  EXPECT_GT(expected_inside, 350);
  EXPECT_EQ(found_inside, expected_inside);
  // The bed's view points are in the left room, on the other island.
  const std::vector<Vec3f>& bed_views = out.goals_by_category.at("h_bed").at(0).view_points;
  ASSERT_FALSE(bed_views.empty());
  for (const Vec3f& p : bed_views) EXPECT_LT(p.x, 2.5f);
}

TEST_F(EpisodeSamplerTest, StartsOnTheGoalsIslandAtTheirGeodesicDistance) {
  const SampledEpisodes out =
      sampleEpisodes(scene_, navmesh_, "two_rooms", kCategories, seenFromRightRoom, 40, 7);
  ASSERT_EQ(out.episodes.size(), 40u);
  EXPECT_EQ(out.rejected.given_up, 0);
  // Most of the right room is within 1 m of the chair's view points.
  EXPECT_GT(out.rejected.too_close, 0);
  const std::vector<Vec3f>& views = out.goals_by_category.at("two_rooms_chair").at(0).view_points;
  NavQuery query(navmesh_);
  const int32_t right_island = query.islandOf({4, 0, 2});
  for (size_t i = 0; i < out.episodes.size(); ++i) {
    const ObjectNavEpisode& e = out.episodes[i];
    EXPECT_EQ(e.episode_id, std::to_string(i));
    EXPECT_EQ(e.scene_id, "two_rooms");
    EXPECT_EQ(e.object_category, "chair");
    EXPECT_TRUE(query.isNavigable(e.start_position, 0.05f));
    EXPECT_EQ(query.islandOf(e.start_position), right_island);
    EXPECT_GE(e.start_yaw, 0.0f);
    EXPECT_LT(e.start_yaw, 2 * kPi);
    EXPECT_GE(e.geodesic_distance, 1.0f);
    // The room is convex and empty: the walk is the straight line to the nearest view point.
    float nearest = kUnreachable;
    for (const Vec3f& v : views) nearest = std::min(nearest, length(v - e.start_position));
    EXPECT_NEAR(e.geodesic_distance, nearest, 0.01f) << i;
  }
}

TEST_F(EpisodeSamplerTest, SameSeedSameEpisodes) {
  EpisodeSamplerParams params;
  params.first_episode_id = 100;
  const auto a =
      sampleEpisodes(scene_, navmesh_, "h", kCategories, seenFromRightRoom, 12, 5, params);
  const auto b =
      sampleEpisodes(scene_, navmesh_, "h", kCategories, seenFromRightRoom, 12, 5, params);
  const auto c =
      sampleEpisodes(scene_, navmesh_, "h", kCategories, seenFromRightRoom, 12, 6, params);
  ASSERT_EQ(a.episodes.size(), 12u);
  ASSERT_EQ(b.episodes.size(), 12u);
  ASSERT_EQ(c.episodes.size(), 12u);
  int32_t differ = 0;
  for (size_t i = 0; i < a.episodes.size(); ++i) {
    EXPECT_EQ(a.episodes[i].episode_id, std::to_string(100 + i));
    EXPECT_EQ(a.episodes[i].start_position.x, b.episodes[i].start_position.x);
    EXPECT_EQ(a.episodes[i].start_position.z, b.episodes[i].start_position.z);
    EXPECT_EQ(a.episodes[i].start_yaw, b.episodes[i].start_yaw);
    EXPECT_EQ(a.episodes[i].geodesic_distance, b.episodes[i].geodesic_distance);
    differ += a.episodes[i].start_position.x != c.episodes[i].start_position.x ? 1 : 0;
  }
  EXPECT_EQ(a.rejected.too_close, b.rejected.too_close);
  EXPECT_GT(differ, 8);
  // Episode i's draws depend on its id only: the same ids sampled alone agree.
  params.first_episode_id = 105;
  const auto tail =
      sampleEpisodes(scene_, navmesh_, "h", kCategories, seenFromRightRoom, 3, 5, params);
  ASSERT_EQ(tail.episodes.size(), 3u);
  for (size_t i = 0; i < 3; ++i)
    EXPECT_EQ(tail.episodes[i].start_position.x, a.episodes[5 + i].start_position.x);
}

TEST_F(EpisodeSamplerTest, DistanceLimitsRejectStarts) {
  EpisodeSamplerParams params;
  params.min_geodesic = 0.5f;
  params.max_geodesic = 0.8f;
  const auto out =
      sampleEpisodes(scene_, navmesh_, "h", kCategories, seenFromRightRoom, 10, 3, params);
  ASSERT_EQ(out.episodes.size(), 10u);
  EXPECT_GT(out.rejected.too_far, 0);
  for (const ObjectNavEpisode& e : out.episodes) {
    EXPECT_GE(e.geodesic_distance, 0.5f);
    EXPECT_LE(e.geodesic_distance, 0.8f);
  }
  // An impossible range gives every episode up, counted, never a silent drop.
  params.min_geodesic = 50.0f;
  params.max_geodesic = 60.0f;
  params.max_attempts = 5;
  const auto none =
      sampleEpisodes(scene_, navmesh_, "h", kCategories, seenFromRightRoom, 4, 3, params);
  EXPECT_TRUE(none.episodes.empty());
  EXPECT_EQ(none.rejected.given_up, 4);
  EXPECT_EQ(none.rejected.too_close, 20);
}

TEST_F(EpisodeSamplerTest, NoGoalNoEpisode) {
  const std::vector<std::string_view> absent = {"sofa"};
  const auto out = sampleEpisodes(scene_, navmesh_, "h", absent, seenFromRightRoom, 5, 1);
  EXPECT_TRUE(out.episodes.empty());
  EXPECT_TRUE(out.goals_by_category.empty());
}

// A unit box, instance 7.
Instance unitBox() {
  Instance inst;
  inst.id = 7;
  inst.category = "chair";
  inst.bounds.extend({0, 0, 0});
  inst.bounds.extend({1, 1, 1});
  return inst;
}

TEST(VisibilityByRays, SeenWhenARayFirstHitsTheInstance) {
  const Instance box = unitBox();
  int32_t calls = 0;
  const VisibilityFn hits_box = visibilityByRays([&](Vec3f o, Vec3f d, float t_max) {
    ++calls;
    EXPECT_NEAR(length(d), 1.0f, 1e-5f);
    // Long enough to reach the box from the eye.
    EXPECT_GE(t_max, length(Vec3f{0.5f, 0.5f, 0.5f} - o) - 1.0f);
    return 7;
  });
  EXPECT_TRUE(hits_box({3, 0.5f, 0.5f}, box));
  EXPECT_EQ(calls, 1);  // the first ray, to the centre, decides
  const VisibilityFn hits_wall = visibilityByRays([&](Vec3f, Vec3f, float) { return 2; });
  EXPECT_FALSE(hits_wall({3, 0.5f, 0.5f}, box));
}

TEST(VisibilityByRays, TriesTheCentreAndTheFaceMidpoints) {
  const Instance box = unitBox();
  const Vec3f eye{0.5f, 0.5f, 4.0f};
  // Where each ray crosses the plane z = 0.5 (the box's middle): the target it aims at.
  std::vector<Vec3f> aimed;
  const VisibilityFn blocked = visibilityByRays([&](Vec3f o, Vec3f d, float) {
    aimed.push_back(o + d * ((0.5f - o.z) / d.z));
    return 0;
  });
  EXPECT_FALSE(blocked(eye, box));
  ASSERT_EQ(aimed.size(), 7u);
  // Centre, then 0.25 m toward each x and y face; the z targets lie on the centre's ray.
  const Vec3f expected[5] = {{0.5f, 0.5f, 0.5f},
                             {0.75f, 0.5f, 0.5f},
                             {0.25f, 0.5f, 0.5f},
                             {0.5f, 0.75f, 0.5f},
                             {0.5f, 0.25f, 0.5f}};
  for (int i = 0; i < 5; ++i) {
    EXPECT_NEAR(aimed[i].x, expected[i].x, 1e-5f) << i;
    EXPECT_NEAR(aimed[i].y, expected[i].y, 1e-5f) << i;
  }
  // The second ray is enough when the first is blocked.
  int32_t calls = 0;
  const VisibilityFn second =
      visibilityByRays([&](Vec3f, Vec3f, float) { return ++calls == 1 ? 0 : 7; });
  EXPECT_TRUE(second(eye, box));
  EXPECT_EQ(calls, 2);
}

TEST(VisibilityByRays, SteepTargetsAreOutOfView) {
  const Instance box = unitBox();
  int32_t calls = 0;
  const VisibilityFn vis = visibilityByRays([&](Vec3f, Vec3f, float) {
    ++calls;
    return 7;
  });
  // Straight above the box: every target is more than 45 degrees below the horizon.
  EXPECT_FALSE(vis({0.5f, 4.0f, 0.5f}, box));
  EXPECT_EQ(calls, 0);
  // With 89 degrees allowed, targets off the vertical axis are tried.
  const VisibilityFn wide = visibilityByRays([&](Vec3f, Vec3f, float) { return 7; }, 89.0f);
  EXPECT_TRUE(wide({0.5f, 4.0f, 0.5f}, box));
}

}  // namespace
}  // namespace cow
