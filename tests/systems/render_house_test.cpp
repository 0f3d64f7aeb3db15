// The renderer on a real generated house: the same seed gives the same pictures, and every
// pixel's instance id is the instance whose geometry is really there.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <map>
#include <optional>
#include <vector>

#include <gtest/gtest.h>

#include "components/camera.hpp"
#include "engine/rng.hpp"
#include "scenes/catalog.hpp"
#include "scenes/categories.hpp"
#include "scenes/house.hpp"
#include "scenes/house_generator.hpp"
#include "scenes/navmesh.hpp"
#include "scenes/scene_builder.hpp"
#include "systems/render.hpp"
#include "tests/support/test_support.hpp"

namespace cow {
namespace {

using testing::testCatalog;

struct Views {
  std::vector<uint8_t> rgb;
  std::vector<float> depth;
  std::vector<InstanceId> instance;
};

// FNV-1a over bytes: a checksum for comparing whole images.
uint64_t checksum(const void* data, size_t bytes, uint64_t h = 0xCBF29CE484222325ull) {
  const auto* p = static_cast<const uint8_t*>(data);
  for (size_t i = 0; i < bytes; ++i) h = (h ^ p[i]) * 0x100000001B3ull;
  return h;
}

std::vector<Pose> navigablePoses(const NavMesh& navmesh, int32_t count) {
  NavQuery query(navmesh);
  Rng rng(12345);
  std::vector<Pose> poses;
  for (int32_t i = 0; i < count; ++i) {
    const std::optional<Vec3f> p =
        query.randomPoint([&] { return rng.uniformFloat(); }, navmesh.largestIsland());
    EXPECT_TRUE(p.has_value());
    if (p) poses.push_back({*p, static_cast<float>(rng.uniform(0.0, 2.0 * kPi))});
  }
  return poses;
}

Views render(const Camera& camera, const RenderScene& scene, const Pose& pose) {
  const size_t n = static_cast<size_t>(camera.width * camera.height);
  Views v{std::vector<uint8_t>(n * 3), std::vector<float>(n), std::vector<InstanceId>(n)};
  renderView(camera, scene, pose, v.rgb, v.depth, v.instance);
  return v;
}

TEST(RenderHouse, SameSeedGivesIdenticalSpecAndPictures) {
  const Catalog catalog = testCatalog();
  const CategoryTable table = CategoryTable::load();
  const HouseSpec a = generateHouse(catalog, table, "habitat-like", "val", 2);
  const HouseSpec b = generateHouse(catalog, table, "habitat-like", "val", 2);
  ASSERT_EQ(houseToJson(a), houseToJson(b));
  const Scene scene_a = buildScene(a, catalog);
  const Scene scene_b = buildScene(b, catalog);
  ASSERT_EQ(meshChecksum(scene_a.mesh), meshChecksum(scene_b.mesh));

  const RenderScene render_a(scene_a), render_b(scene_b);
  const NavMesh navmesh = NavMesh::build(scene_a);
  Camera camera;
  uint64_t sum_a = 0xCBF29CE484222325ull, sum_b = sum_a;
  for (const Pose& pose : navigablePoses(navmesh, 6)) {
    const Views va = render(camera, render_a, pose), vb = render(camera, render_b, pose);
    sum_a = checksum(va.rgb.data(), va.rgb.size(), sum_a);
    sum_a = checksum(va.depth.data(), va.depth.size() * sizeof(float), sum_a);
    sum_a = checksum(va.instance.data(), va.instance.size() * sizeof(InstanceId), sum_a);
    sum_b = checksum(vb.rgb.data(), vb.rgb.size(), sum_b);
    sum_b = checksum(vb.depth.data(), vb.depth.size() * sizeof(float), sum_b);
    sum_b = checksum(vb.instance.data(), vb.instance.size() * sizeof(InstanceId), sum_b);
  }
  EXPECT_EQ(sum_a, sum_b);

  // A different house gives different pictures (the checksum is not blind).
  const Scene other = buildScene(generateHouse(catalog, table, "habitat-like", "val", 3), catalog);
  EXPECT_NE(meshChecksum(other.mesh), meshChecksum(scene_a.mesh));
}

// The BVH's build quality changes how fast it is built and traced, not what it finds: the
// medium quality the world builds sees the same surface (instance) with the same colour at every
// pixel as the high one, and the same depth up to the last bits of a float where two triangles'
// hits tie.
TEST(RenderHouse, EveryBvhQualityDrawsTheSamePictures) {
  const Catalog catalog = testCatalog();
  const Scene scene =
      buildScene(generateHouse(catalog, CategoryTable::load(), "habitat-like", "val", 2), catalog);
  const RenderScene high(scene, BvhQuality::kHigh), medium(scene, BvhQuality::kMedium);
  const NavMesh navmesh = NavMesh::build(scene);
  Camera camera;
  int64_t depth_differs = 0, pixels = 0;
  for (const Pose& pose : navigablePoses(navmesh, 6)) {
    const Views h = render(camera, high, pose);
    const Views m = render(camera, medium, pose);
    ASSERT_EQ(m.instance, h.instance);
    ASSERT_EQ(m.rgb, h.rgb);
    for (size_t i = 0; i < h.depth.size(); ++i) {
      ASSERT_NEAR(m.depth[i], h.depth[i], 1e-6f * std::max(1.0f, h.depth[i])) << i;
      depth_differs += m.depth[i] != h.depth[i];
      ++pixels;
    }
  }
  // Ties are rare: at most one pixel in a thousand.
  EXPECT_LE(depth_differs * 1000, pixels);
}

TEST(RenderHouse, InstanceIdsMatchTheSpecGeometry) {
  const Catalog catalog = testCatalog();
  const CategoryTable table = CategoryTable::load();
  const HouseSpec spec = generateHouse(catalog, table, "habitat-like", "val", 0);
  const Scene scene = buildScene(spec, catalog);
  const RenderScene render_scene(scene);
  const NavMesh navmesh = NavMesh::build(scene);

  // Instance id -> category as the spec says (items and sub-mesh parts).
  std::map<int32_t, std::string> spec_category;
  for (const PlacedItem& item : spec.items) spec_category[item.instance] = item.category;
  for (const SubmeshInstance& part : spec.submeshes) spec_category[part.instance] = part.category;

  Camera camera;
  camera.width = 96;
  camera.height = 72;
  const float tan_x = std::tan(camera.hfov_rad * 0.5f);
  const float tan_y = tan_x * static_cast<float>(camera.height) / static_cast<float>(camera.width);
  int64_t hits = 0, inside = 0;
  std::map<std::string, int32_t> categories_seen;
  for (const Pose& pose : navigablePoses(navmesh, 8)) {
    const Views v = render(camera, render_scene, pose);
    const Vec3f eye = pose.position + Vec3f{0, camera.camera_height, 0};
    const Vec3f forward = forwardOf(pose.yaw);
    const Vec3f right{std::cos(pose.yaw), 0.0f, -std::sin(pose.yaw)};
    for (int32_t y = 0; y < camera.height; ++y) {
      for (int32_t x = 0; x < camera.width; ++x) {
        const size_t i = static_cast<size_t>(y * camera.width + x);
        const int32_t id = v.instance[i];
        if (id == 0) {
          EXPECT_EQ(v.depth[i], 0.0f);
          continue;
        }
        ASSERT_GE(id, 1);
        ASSERT_LE(id, static_cast<int32_t>(scene.instances.size()));
        const Instance& inst = scene.instances[static_cast<size_t>(id - 1)];
        ASSERT_EQ(inst.id, id);
        if (auto it = spec_category.find(id); it != spec_category.end()) {
          EXPECT_EQ(inst.category, it->second) << "instance " << id;
          ++categories_seen[inst.category];
        }
        // Back-project the pixel with its depth: the point must lie on that instance's box.
        const float px = (2.0f * (static_cast<float>(x) + 0.5f) / camera.width - 1.0f) * tan_x;
        const float py = (1.0f - 2.0f * (static_cast<float>(y) + 0.5f) / camera.height) * tan_y;
        const float d = v.depth[i];
        const Vec3f p = eye + right * (px * d) + Vec3f{0, py * d, 0} + forward * d;
        const float eps = 0.01f;
        ++hits;
        inside += p.x >= inst.bounds.lo.x - eps && p.x <= inst.bounds.hi.x + eps &&
                  p.y >= inst.bounds.lo.y - eps && p.y <= inst.bounds.hi.y + eps &&
                  p.z >= inst.bounds.lo.z - eps && p.z <= inst.bounds.hi.z + eps;
      }
    }
  }
  ASSERT_GT(hits, 8 * 96 * 72 / 2);
  EXPECT_EQ(inside, hits);
  EXPECT_GE(categories_seen.size(), 2u) << "the views should show furniture, not only walls";
}

}  // namespace
}  // namespace cow
