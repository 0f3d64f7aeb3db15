// Episodes sampled on a real generated house with line of sight from the renderer's BVH, and
// the line-of-sight query itself on a one-room house.
#include <cmath>
#include <set>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "scenes/catalog.hpp"
#include "scenes/categories.hpp"
#include "scenes/episodes.hpp"
#include "scenes/house_generator.hpp"
#include "scenes/navmesh.hpp"
#include "scenes/scene_builder.hpp"
#include "systems/render.hpp"
#include "tests/support/test_support.hpp"

namespace cow {
namespace {

using testing::testCatalog;

float footprintDistance(const Aabb& box, Vec3f p) {
  const float dx = std::max({box.lo.x - p.x, 0.0f, p.x - box.hi.x});
  const float dz = std::max({box.lo.z - p.z, 0.0f, p.z - box.hi.z});
  return std::hypot(dx, dz);
}

TEST(FirstHitInstance, MeetsTheNearestSurfaceOfTheRoom) {
  // Instances: floor 1, ceiling 2, walls 3-6 (the low-z wall first, counter-clockwise).
  const Scene scene = buildScene(testing::oneRoomShell(), testCatalog());
  const RenderScene render(scene);
  const Vec3f eye{2.5f, 1.0f, 1.5f};
  EXPECT_EQ(firstHitInstance(render, eye, {0, -1, 0}, 10.0f), 1);
  EXPECT_EQ(firstHitInstance(render, eye, {0, 1, 0}, 10.0f), 2);
  EXPECT_EQ(firstHitInstance(render, eye, {0, 0, -1}, 10.0f), 3);  // wall z = 0, beside the door
  EXPECT_EQ(firstHitInstance(render, eye, {1, 0, 0}, 10.0f), 4);   // wall x = 4
  EXPECT_EQ(firstHitInstance(render, eye, {0, 0, 1}, 10.0f), 5);   // wall z = 3
  EXPECT_EQ(firstHitInstance(render, eye, {-1, 0, 0}, 10.0f), 6);  // wall x = 0
  // The floor is 1 m below: a shorter ray meets nothing.
  EXPECT_EQ(firstHitInstance(render, eye, {0, -1, 0}, 0.9f), 0);
  // Through the door (x 0.8-1.7, up to 2 m) into the empty outside.
  EXPECT_EQ(firstHitInstance(render, {1.25f, 1.0f, 1.5f}, {0, 0, -1}, 100.0f), 0);
}

class GeneratedHouseEpisodes : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    catalog_ = new Catalog(testCatalog());
    const CategoryTable table = CategoryTable::load();
    scene_ =
        new Scene(buildScene(generateHouse(*catalog_, table, "habitat-like", "val", 0), *catalog_));
    navmesh_ = new NavMesh(NavMesh::build(*scene_));
    render_ = new RenderScene(*scene_);
  }
  static void TearDownTestSuite() {
    delete render_;
    delete navmesh_;
    delete scene_;
    delete catalog_;
  }
  static SampledEpisodes sample(int32_t count, uint64_t seed,
                                const EpisodeSamplerParams& params = {}) {
    const VisibilityFn visible = visibilityByRays(
        [](Vec3f o, Vec3f d, float t_max) { return firstHitInstance(*render_, o, d, t_max); });
    return sampleEpisodes(*scene_, *navmesh_, "habitat-like_val_0000",
                          presetCategories("habitat-like"), visible, count, seed, params);
  }

  static Catalog* catalog_;
  static Scene* scene_;
  static NavMesh* navmesh_;
  static RenderScene* render_;
};
Catalog* GeneratedHouseEpisodes::catalog_ = nullptr;
Scene* GeneratedHouseEpisodes::scene_ = nullptr;
NavMesh* GeneratedHouseEpisodes::navmesh_ = nullptr;
RenderScene* GeneratedHouseEpisodes::render_ = nullptr;

TEST_F(GeneratedHouseEpisodes, EpisodesAreNavigableWithTrueGeodesics) {
  const SampledEpisodes out = sample(30, 11);
  ASSERT_EQ(out.episodes.size(), 30u);
  ASSERT_FALSE(out.goals_by_category.empty());
  NavQuery query(*navmesh_);
  std::set<std::string> categories;
  for (const ObjectNavEpisode& e : out.episodes) {
    categories.insert(e.object_category);
    EXPECT_TRUE(query.isNavigable(e.start_position, 0.05f)) << e.episode_id;
    const auto it = out.goals_by_category.find(goalsKey(e.scene_id, e.object_category));
    ASSERT_NE(it, out.goals_by_category.end()) << e.object_category;
    std::vector<Vec3f> views;
    for (const ObjectGoal& g : it->second)
      views.insert(views.end(), g.view_points.begin(), g.view_points.end());
    const float recomputed = query.geodesicDistanceToAny(e.start_position, views);
    EXPECT_TRUE(std::isfinite(recomputed)) << e.episode_id;
    EXPECT_EQ(e.geodesic_distance, recomputed) << e.episode_id;
    EXPECT_GE(e.geodesic_distance, 1.0f);
    EXPECT_LE(e.geodesic_distance, 30.0f);
  }
  // Uniform over the categories present: 30 episodes touch several of them.
  EXPECT_GE(categories.size(), 3u);
}

TEST_F(GeneratedHouseEpisodes, ViewPointsAreNavigableNearAndSeeTheGoal) {
  const SampledEpisodes out = sample(0, 1);
  NavQuery query(*navmesh_);
  size_t goals = 0;
  for (const auto& [key, list] : out.goals_by_category) {
    for (const ObjectGoal& g : list) {
      ++goals;
      ASSERT_GE(g.object_id, 1);
      const Instance& inst = scene_->instances[static_cast<size_t>(g.object_id - 1)];
      EXPECT_EQ(inst.category, g.object_category);
      EXPECT_EQ(key, goalsKey("habitat-like_val_0000", inst.category));
      ASSERT_FALSE(g.view_points.empty()) << key;
      for (const Vec3f& p : g.view_points) {
        EXPECT_TRUE(query.isNavigable(p, 0.05f)) << key;
        EXPECT_LE(footprintDistance(inst.bounds, p), 1.0f + 1e-5f) << key;
        // Independent check of line of sight: a ray toward some point of the instance's box
        // from the eye meets the instance first.
        const Vec3f eye = p + Vec3f{0, 0.88f, 0};
        bool seen = false;
        for (float fx : {0.25f, 0.5f, 0.75f})
          for (float fy : {0.25f, 0.5f, 0.75f})
            for (float fz : {0.25f, 0.5f, 0.75f}) {
              const Vec3f t = inst.bounds.lo + inst.bounds.size() * Vec3f{fx, fy, fz};
              const Vec3f d = normalize(t - eye);
              seen = seen || firstHitInstance(*render_, eye, d, 100.0f) == g.object_id;
            }
        EXPECT_TRUE(seen) << key;
      }
    }
  }
  EXPECT_GE(goals, 3u);
}

TEST_F(GeneratedHouseEpisodes, SameSeedSameEpisodes) {
  const SampledEpisodes a = sample(10, 3), b = sample(10, 3);
  ASSERT_EQ(a.episodes.size(), b.episodes.size());
  ObjectNavDataset da, db;
  da.episodes = a.episodes;
  da.goals_by_category = a.goals_by_category;
  db.episodes = b.episodes;
  db.goals_by_category = b.goals_by_category;
  EXPECT_EQ(objectNavDatasetToJson(da), objectNavDatasetToJson(db));
}

// Long samplings report how far they are (episodes gen once printed nothing for minutes), and
// reporting changes no episode.
TEST_F(GeneratedHouseEpisodes, ProgressIsReportedEvery256Episodes) {
  std::vector<int32_t> reported;
  EpisodeSamplerParams params;
  params.progress = [&](int32_t drawn) { reported.push_back(drawn); };
  const SampledEpisodes with = sample(600, 5, params), without = sample(600, 5);
  EXPECT_EQ(reported, (std::vector<int32_t>{256, 512}));
  ASSERT_EQ(with.episodes.size(), without.episodes.size());
  for (size_t i = 0; i < with.episodes.size(); ++i)
    EXPECT_EQ(with.episodes[i].start_position.x, without.episodes[i].start_position.x) << i;
}

}  // namespace
}  // namespace cow
