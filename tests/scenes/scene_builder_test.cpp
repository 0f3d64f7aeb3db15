// Tests of scene building (scenes/scene_builder.hpp): an analytic one-room house checked by
// ray casts and face normals, and a generated house built twice from its spec and its file.
#include "scenes/scene_builder.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <atomic>
#include <cmath>
#include <numbers>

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

// A window (an opening above a sill) leaves the wall below it; a sloping wall's top follows
// its slope, openings under it included.
TEST(SceneBuilder, WindowSillsAndSlopingWallsAreSolidWhereTheyShouldBe) {
  HouseSpec spec = testing::oneRoomShell();
  spec.walls[1].doors.push_back({1.5f, 1.0f, 2.0f, 0.9f});  // x = 4, z 1..2, y 0.9..2
  spec.walls[2].height_b = 1.2f;                            // (4, 3) at 2.6 down to (0, 3) at 1.2
  const Scene scene = buildScene(spec, fixture().catalog);
  auto through = [&](float y, float z) { return hits(scene, {3.5f, y, z}, {4.5f, y, z}); };
  EXPECT_EQ(through(0.5f, 1.4f), (std::vector<int32_t>{4, 4}));  // the sill
  EXPECT_TRUE(through(1.5f, 1.5f).empty());                      // the window
  EXPECT_EQ(through(2.2f, 1.4f), (std::vector<int32_t>{4, 4}));  // the lintel
  EXPECT_EQ(through(1.5f, 0.5f), (std::vector<int32_t>{4, 4}));  // beside it
  const Aabb& sloping = scene.instances[4].bounds;
  EXPECT_NEAR(sloping.hi.y, 2.6f, 1e-5f);
  // 1 m from its low end the top is at 1.2 + 1.4 / 4 = 1.55 m.
  auto across = [&](float x, float y) { return hits(scene, {x, y, 2.5f}, {x, y, 3.5f}); };
  EXPECT_EQ(across(1.0f, 1.5f), (std::vector<int32_t>{5, 5}));
  EXPECT_TRUE(across(1.0f, 1.6f).empty());
  EXPECT_EQ(across(3.0f, 2.0f), (std::vector<int32_t>{5, 5}));
}

// An L-shaped room: its floor covers the L and not the notch, every triangle facing up.
TEST(SceneBuilder, ConcaveRoomFloorsCoverTheirOutline) {
  HouseSpec spec = testing::oneRoomShell();
  spec.walls.clear();
  // Counter-clockwise seen from +Y: the (x, z) shoelace sum is negative.
  spec.rooms[0].polygon = {{0, 0}, {0, 3}, {4, 3}, {4, 2}, {1, 2}, {1, 0}};
  const Scene scene = buildScene(spec, fixture().catalog);
  EXPECT_FLOAT_EQ(scene.rooms[0].area, 6.0f);
  float floor_area = 0;
  const SceneMesh& m = scene.mesh;
  for (size_t t = 0; t < m.triangles.size(); ++t) {
    if (m.triangle_instance[t] != 1) continue;
    const Vec3f a = m.positions[m.triangles[t][0]], b = m.positions[m.triangles[t][1]],
                c = m.positions[m.triangles[t][2]];
    floor_area += 0.5f * length(cross(b - a, c - a));
    EXPECT_GT(normalOf(m, t).y, 0.99f);
  }
  EXPECT_NEAR(floor_area, 6.0f, 1e-4f);
  auto down = [&](float x, float z) { return hits(scene, {x, 1.0f, z}, {x, -1.0f, z}); };
  EXPECT_EQ(down(0.5f, 0.5f), (std::vector<int32_t>{1}));
  EXPECT_EQ(down(3.5f, 2.5f), (std::vector<int32_t>{1}));
  EXPECT_TRUE(down(3.0f, 1.0f).empty());  // the notch
}

// Imported homes' colours: a room's floor and a wall side take theirs, the rest the defaults.
TEST(SceneBuilder, RoomAndWallColoursBecomeTheirMaterials) {
  HouseSpec spec = testing::oneRoomShell();
  spec.rooms[0].floor_texture.clear();
  spec.rooms[0].wall_texture.clear();
  spec.rooms[0].floor_color = Vec3f{0.1f, 0.2f, 0.3f};
  spec.walls[0].colors[0] = Vec3f{0.9f, 0.1f, 0.1f};
  const Scene scene = buildScene(spec, fixture().catalog);
  const SceneMesh& m = scene.mesh;
  bool floor_seen = false, inner_seen = false, outer_seen = false;
  for (size_t t = 0; t < m.triangles.size(); ++t) {
    const Material& mat = scene.materials[m.triangle_material[t]];
    // The wall's faces lie at z = +-5 cm, along x (unlike its jambs, top and bottom).
    float z_lo = 1, z_hi = -1, y_lo = 9, y_hi = -9;
    for (uint32_t v : m.triangles[t]) {
      z_lo = std::min(z_lo, m.positions[v].z);
      z_hi = std::max(z_hi, m.positions[v].z);
      y_lo = std::min(y_lo, m.positions[v].y);
      y_hi = std::max(y_hi, m.positions[v].y);
    }
    const bool face = z_hi - z_lo < 1e-6f && y_hi - y_lo > 0.1f;
    if (m.triangle_instance[t] == 1) {
      EXPECT_NEAR(mat.diffuse.z, 0.3f, 1e-6f);
      floor_seen = true;
    }
    if (m.triangle_instance[t] == 3 && face && z_lo > 0.04f) {  // faces the room
      EXPECT_NEAR(mat.diffuse.x, 0.9f, 1e-6f);
      inner_seen = true;
    }
    if (m.triangle_instance[t] == 3 && face && z_lo < -0.04f) {  // faces outside: the default
      EXPECT_NEAR(mat.diffuse.x, 0.85f, 1e-6f);
      outer_seen = true;
    }
  }
  EXPECT_TRUE(floor_seen && inner_seen && outer_seen);
}

// A placement's mirror, own model rotation and colour, against the same model placed plainly.
TEST(SceneBuilder, MirroredTurnedAndRecolouredModels) {
  const Catalog& catalog = fixture().catalog;
  HouseSpec spec = testing::oneRoomShell();
  PlacedItem chair;
  chair.item_id = "eTeks#chair";
  chair.room = 0;
  chair.position = {2, 0, 1.5f};
  chair.size = {0.4f, 0.9f, 0.42f};
  ASSERT_NE(catalog.model(chair.item_id), nullptr);
  const auto place = [&](PlacedItem p) {
    HouseSpec h = spec;
    p.instance = 7;
    h.items.push_back(p);
    return buildScene(h, catalog);
  };
  // The chair's vertices, relative to its position, in model vertex order.
  const auto vertices = [](const Scene& scene) {
    std::vector<Vec3f> out;
    std::vector<bool> seen(scene.mesh.positions.size(), false);
    for (size_t t = 0; t < scene.mesh.triangles.size(); ++t)
      if (scene.mesh.triangle_instance[t] == 7)
        for (uint32_t v : scene.mesh.triangles[t]) seen[v] = true;
    for (size_t v = 0; v < seen.size(); ++v)
      if (seen[v]) out.push_back(scene.mesh.positions[v] - Vec3f{2, 0, 1.5f});
    return out;
  };
  const Scene plain = place(chair);
  const std::vector<Vec3f> base = vertices(plain);
  ASSERT_GT(base.size(), 10u);

  PlacedItem mirrored = chair;
  mirrored.mirrored = true;
  const Scene mirror_scene = place(mirrored);
  const std::vector<Vec3f> flipped = vertices(mirror_scene);
  ASSERT_EQ(flipped.size(), base.size());
  for (size_t i = 0; i < base.size(); ++i) {
    EXPECT_NEAR(flipped[i].x, -base[i].x, 1e-5f);
    EXPECT_NEAR(flipped[i].y, base[i].y, 1e-5f);
    EXPECT_NEAR(flipped[i].z, base[i].z, 1e-5f);
  }
  // The mirror keeps faces facing out: each triangle's normal is the plain one's mirrored.
  size_t first = 0;
  while (plain.mesh.triangle_instance[first] != 7) ++first;
  const Vec3f n0 = normalOf(plain.mesh, first), n1 = normalOf(mirror_scene.mesh, first);
  EXPECT_NEAR(n1.x, -n0.x, 1e-4f);
  EXPECT_NEAR(n1.z, n0.z, 1e-4f);

  // Turned half round by its own rotation = placed with half a turn of yaw.
  PlacedItem turned = chair;
  turned.model_rotation = std::array<float, 9>{-1, 0, 0, 0, 1, 0, 0, 0, -1};
  PlacedItem yawed = chair;
  yawed.yaw = std::numbers::pi_v<float>;
  const std::vector<Vec3f> a = vertices(place(turned)), b = vertices(place(yawed));
  ASSERT_EQ(a.size(), b.size());
  for (size_t i = 0; i < a.size(); ++i) EXPECT_NEAR(length(a[i] - b[i]), 0, 1e-4f);

  PlacedItem red = chair;
  red.color = Vec3f{1, 0, 0};
  const Scene red_scene = place(red);
  for (size_t t = 0; t < red_scene.mesh.triangles.size(); ++t) {
    if (red_scene.mesh.triangle_instance[t] != 7) continue;
    const Material& mat = red_scene.materials[red_scene.mesh.triangle_material[t]];
    EXPECT_EQ(mat.texture, -1);
    EXPECT_FLOAT_EQ(mat.diffuse.x, 1);
    EXPECT_FLOAT_EQ(mat.diffuse.y, 0);
  }
}

}  // namespace
}  // namespace cow
