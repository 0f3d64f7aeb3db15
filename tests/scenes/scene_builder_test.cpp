// Tests of scene building (scenes/scene_builder.hpp): an analytic one-room house checked by
// ray casts and face normals, and a generated house built twice from its spec and its file.
#include "scenes/scene_builder.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <atomic>
#include <cmath>

#include "scenes/categories.hpp"
#include "scenes/house_generator.hpp"
#include "tests/support/test_support.hpp"

namespace cow {
namespace {

namespace fs = std::filesystem;

struct Fixture {
  testing::TempDir dir{"cow-scene-builder"};
  Catalog catalog = testing::testCatalog();
};

Fixture& fixture() {
  static Fixture f;
  return f;
}

// One 4 m x 3 m room, walls on its outline, a door centred 1.25 m along the low-z wall, and one
// item whose model does not exist.
HouseSpec oneRoom() {
  HouseSpec s = testing::oneRoomShell();
  PlacedItem ghost;
  ghost.instance = 7;
  ghost.item_id = "nowhere#ghost";
  ghost.category = "chair";
  ghost.room = 0;
  ghost.position = {2, 0, 1.5f};
  ghost.size = {0.5f, 0.9f, 0.5f};
  s.items.push_back(ghost);
  return s;
}

// Segment p -> q against every triangle (Moller-Trumbore); returns the instance ids hit.
std::vector<int32_t> hits(const Scene& scene, Vec3f p, Vec3f q) {
  std::vector<int32_t> out;
  const Vec3f dir = q - p;
  const SceneMesh& m = scene.mesh;
  for (size_t t = 0; t < m.triangles.size(); ++t) {
    const Vec3f a = m.positions[m.triangles[t][0]], b = m.positions[m.triangles[t][1]],
                c = m.positions[m.triangles[t][2]];
    const Vec3f e1 = b - a, e2 = c - a, h = cross(dir, e2);
    const float det = dot(e1, h);
    if (std::abs(det) < 1e-12f) continue;
    const Vec3f s = p - a;
    const float u = dot(s, h) / det;
    const Vec3f qv = cross(s, e1);
    const float v = dot(dir, qv) / det;
    const float tt = dot(e2, qv) / det;
    if (u >= 0 && v >= 0 && u + v <= 1 && tt >= 0 && tt <= 1) out.push_back(m.triangle_instance[t]);
  }
  return out;
}

Vec3f normalOf(const SceneMesh& m, size_t t) {
  const Vec3f a = m.positions[m.triangles[t][0]], b = m.positions[m.triangles[t][1]],
              c = m.positions[m.triangles[t][2]];
  return normalize(cross(b - a, c - a));
}

TEST(SceneBuilder, OneRoomHouseHasFloorCeilingAndWallsWithADoor) {
  const Scene scene = buildScene(oneRoom(), fixture().catalog);
  ASSERT_EQ(scene.instances.size(), 7u);
  for (size_t i = 0; i < scene.instances.size(); ++i)
    EXPECT_EQ(scene.instances[i].id, static_cast<int32_t>(i) + 1);
  EXPECT_EQ(scene.instances[0].category, "floor");
  EXPECT_EQ(scene.instances[1].category, "ceiling");
  EXPECT_EQ(scene.instances[2].category, "wall");
  EXPECT_EQ(scene.instances[6].category, "chair");
  // Floor 2 + ceiling 2 + three plain walls of 12 + the door wall as 3 boxes of 12.
  EXPECT_EQ(scene.mesh.triangles.size(), 76u);
  EXPECT_TRUE(scene.instances[6].bounds.empty());  // its model is missing: no triangles
  ASSERT_EQ(scene.rooms.size(), 1u);
  EXPECT_FLOAT_EQ(scene.rooms[0].area, 12.0f);

  const Aabb floor = scene.instances[0].bounds;
  EXPECT_FLOAT_EQ(floor.lo.x, 0);
  EXPECT_FLOAT_EQ(floor.hi.x, 4);
  EXPECT_FLOAT_EQ(floor.hi.z, 3);
  EXPECT_FLOAT_EQ(floor.hi.y, 0);
  EXPECT_FLOAT_EQ(scene.instances[1].bounds.lo.y, 2.6f);
  // Wall boxes are 10 cm thick about the outline.
  EXPECT_FLOAT_EQ(scene.instances[2].bounds.lo.z, -0.05f);
  EXPECT_FLOAT_EQ(scene.instances[2].bounds.hi.z, 0.05f);

  // Floor faces up, ceiling faces down.
  for (size_t t = 0; t < scene.mesh.triangles.size(); ++t) {
    const int32_t id = scene.mesh.triangle_instance[t];
    if (id == 1) {
      EXPECT_GT(normalOf(scene.mesh, t).y, 0.99f);
    }
    if (id == 2) {
      EXPECT_LT(normalOf(scene.mesh, t).y, -0.99f);
    }
  }
  // Through the door opening nothing is hit; through the wall beside it both faces are, and
  // above the opening the lintel is.
  EXPECT_TRUE(hits(scene, {1.25f, 1.0f, -0.5f}, {1.25f, 1.0f, 0.5f}).empty());
  EXPECT_EQ(hits(scene, {3.0f, 1.0f, -0.5f}, {3.0f, 1.0f, 0.5f}), (std::vector<int32_t>{3, 3}));
  EXPECT_EQ(hits(scene, {1.1f, 2.2f, -0.5f}, {1.1f, 2.2f, 0.5f}), (std::vector<int32_t>{3, 3}));
  // A vertical ray in the room meets exactly the floor and the ceiling.
  std::vector<int32_t> up = hits(scene, {2.0f, -1.0f, 1.0f}, {2.0f, 5.0f, 1.0f});
  std::sort(up.begin(), up.end());
  EXPECT_EQ(up, (std::vector<int32_t>{1, 2}));
}

TEST(SceneBuilder, SurfacesAreTiledWithTheirTextures) {
  const Scene scene = buildScene(oneRoom(), fixture().catalog);
  const Catalog::TileTexture* wood = nullptr;
  for (const Catalog::TileTexture& t : fixture().catalog.textures())
    if (t.id == "eTeks#woodenFloor") wood = &t;
  ASSERT_NE(wood, nullptr);
  // One image per texture id however many walls use it: floor wood + wall roughcast.
  EXPECT_EQ(scene.textures.size(), 2u);
  const SceneMesh& m = scene.mesh;
  int inner_faces = 0;
  for (size_t t = 0; t < m.triangles.size(); ++t) {
    const Material& mat = scene.materials[m.triangle_material[t]];
    if (m.triangle_instance[t] == 1) {
      ASSERT_GE(mat.texture, 0);
      for (uint32_t v : m.triangles[t]) {
        EXPECT_NEAR(m.uvs[v].x, m.positions[v].x / wood->width_m, 1e-5f);
        EXPECT_NEAR(m.uvs[v].y, m.positions[v].z / wood->height_m, 1e-5f);
      }
    }
    // The wall faces inside the room (5 cm in from the outline) carry the room's wall texture.
    Vec3f centroid = (m.positions[m.triangles[t][0]] + m.positions[m.triangles[t][1]] +
                      m.positions[m.triangles[t][2]]) *
                     (1.0f / 3);
    const bool inside =
        centroid.x > 0.049f && centroid.x < 3.951f && centroid.z > 0.049f && centroid.z < 2.951f;
    if (m.triangle_instance[t] >= 3 && m.triangle_instance[t] <= 6 && inside) {
      ++inner_faces;
      EXPECT_GE(mat.texture, 0);
    }
  }
  // Three plain walls and the door wall's three boxes (two sides, the lintel): 6 inner faces.
  EXPECT_EQ(inner_faces, 12);
}

TEST(SceneBuilder, GeneratedHouseRebuildsIdenticallyFromItsFile) {
  const Catalog& catalog = fixture().catalog;
  const CategoryTable table = CategoryTable::load();
  const HouseSpec spec = generateHouse(catalog, table, "robothor-like", "val", 0);
  const fs::path file = fixture().dir.path() / "house.json";
  writeHouse(file, spec);
  const Scene a = buildScene(spec, catalog);
  const Scene b = buildScene(readHouse(file), catalog);
  ASSERT_EQ(a.instances.size(), static_cast<size_t>(spec.maxInstance()));
  ASSERT_EQ(a.instances.size(), b.instances.size());
  for (size_t i = 0; i < a.instances.size(); ++i) {
    EXPECT_EQ(a.instances[i].id, b.instances[i].id);
    EXPECT_EQ(a.instances[i].category, b.instances[i].category);
    EXPECT_EQ(a.instances[i].item_id, b.instances[i].item_id);
  }
  EXPECT_EQ(a.mesh.triangles.size(), b.mesh.triangles.size());
  EXPECT_EQ(meshChecksum(a.mesh), meshChecksum(b.mesh));
  EXPECT_GT(a.mesh.triangles.size(), 10000u);

  // Every triangle names a real instance and material.
  for (size_t t = 0; t < a.mesh.triangles.size(); ++t) {
    ASSERT_GE(a.mesh.triangle_instance[t], 1);
    ASSERT_LE(a.mesh.triangle_instance[t], static_cast<int32_t>(a.instances.size()));
    ASSERT_GE(a.mesh.triangle_material[t], 0);
    ASSERT_LT(a.mesh.triangle_material[t], static_cast<int32_t>(a.materials.size()));
  }
  // Sub-mesh parts got triangles of their own.
  for (const SubmeshInstance& s : spec.submeshes)
    EXPECT_FALSE(a.instances[s.instance - 1].bounds.empty()) << s.category << " " << s.instance;
  // Each model lands where the spec put it: its box is the placed footprint turned by the yaw.
  int exact = 0, checked = 0;
  for (const PlacedItem& p : spec.items) {
    const Aabb& box = a.instances[p.instance - 1].bounds;
    if (box.empty()) continue;
    ++checked;
    const float c = std::abs(std::cos(p.yaw)), s = std::abs(std::sin(p.yaw));
    const float hw = 0.5f * (p.size.x * c + p.size.z * s),
                hd = 0.5f * (p.size.x * s + p.size.z * c);
    constexpr float kTol = 0.01f;
    EXPECT_GE(box.lo.x, p.position.x - hw - kTol) << p.item_id;
    EXPECT_LE(box.hi.x, p.position.x + hw + kTol) << p.item_id;
    EXPECT_GE(box.lo.z, p.position.z - hd - kTol) << p.item_id;
    EXPECT_LE(box.hi.z, p.position.z + hd + kTol) << p.item_id;
    EXPECT_GE(box.lo.y, p.position.y - kTol) << p.item_id;
    EXPECT_LE(box.hi.y, p.position.y + p.size.y + kTol) << p.item_id;
    if (std::abs(box.lo.x - (p.position.x - hw)) < kTol &&
        std::abs(box.hi.z - (p.position.z + hd)) < kTol &&
        std::abs(box.hi.y - (p.position.y + p.size.y)) < kTol)
      ++exact;
  }
  EXPECT_GT(checked, static_cast<int>(spec.items.size()) * 9 / 10);
  EXPECT_GT(exact, checked * 3 / 4);
}

}  // namespace
}  // namespace cow
