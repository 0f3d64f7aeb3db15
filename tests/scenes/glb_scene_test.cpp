// Tests of GLB scenes (scenes/glb_scene.hpp): a generated house written and read back keeps its
// triangles (count, bounds, area), materials, textures, instances, categories and rooms; a
// hand-made GLB of nodes with transforms lands where glTF's rules put it; broken files are one
// error naming the file (and the mesh).
#include "scenes/glb_scene.hpp"

#include <tiny_gltf.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>

#include "engine/error.hpp"
#include "scenes/categories.hpp"
#include "scenes/house_generator.hpp"
#include "scenes/scene_builder.hpp"
#include "tests/scenes/glb_scan.hpp"
#include "tests/support/test_support.hpp"

namespace cow {
namespace {

namespace fs = std::filesystem;

double triangleArea(const SceneMesh& m, size_t t) {
  const Vec3f a = m.positions[m.triangles[t][0]], b = m.positions[m.triangles[t][1]],
              c = m.positions[m.triangles[t][2]];
  return 0.5 * static_cast<double>(length(cross(b - a, c - a)));
}

std::string errorOf(const fs::path& path) {
  try {
    readGlb(path);
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(GlbScene, AGeneratedHouseSurvivesTheRoundTrip) {
  testing::TempDir dir("cow-glb");
  const Catalog catalog = testing::testCatalog();
  const HouseSpec spec = generateHouse(catalog, CategoryTable::load(), "robothor-like", "val", 0);
  const Scene a = buildScene(spec, catalog);
  const fs::path file = dir.path() / "house.glb";
  writeGlb(a, file);
  const Scene b = readGlb(file);

  EXPECT_EQ(b.name, a.name);
  EXPECT_FLOAT_EQ(b.ceiling_height, a.ceiling_height);
  ASSERT_EQ(b.mesh.triangles.size(), a.mesh.triangles.size());
  for (int k = 0; k < 3; ++k) {
    EXPECT_FLOAT_EQ((&b.bounds.lo.x)[k], (&a.bounds.lo.x)[k]);
    EXPECT_FLOAT_EQ((&b.bounds.hi.x)[k], (&a.bounds.hi.x)[k]);
  }
  // Per instance: the same triangles' count and area, the same box, name and category.
  ASSERT_EQ(b.instances.size(), a.instances.size());
  std::vector<double> area_a(a.instances.size() + 1, 0), area_b(b.instances.size() + 1, 0);
  std::vector<size_t> count_a(a.instances.size() + 1, 0), count_b(b.instances.size() + 1, 0);
  double total_a = 0, total_b = 0;
  for (size_t t = 0; t < a.mesh.triangles.size(); ++t) {
    area_a[a.mesh.triangle_instance[t]] += triangleArea(a.mesh, t);
    ++count_a[a.mesh.triangle_instance[t]];
    total_a += triangleArea(a.mesh, t);
    area_b[b.mesh.triangle_instance[t]] += triangleArea(b.mesh, t);
    ++count_b[b.mesh.triangle_instance[t]];
    total_b += triangleArea(b.mesh, t);
  }
  EXPECT_NEAR(total_b, total_a, 1e-4 * total_a);
  for (size_t i = 0; i < a.instances.size(); ++i) {
    const Instance &x = a.instances[i], &y = b.instances[i];
    EXPECT_EQ(y.id, x.id);
    EXPECT_EQ(y.category, x.category) << x.id;
    EXPECT_EQ(y.name, x.name.empty() ? "instance " + std::to_string(x.id) : x.name);
    EXPECT_EQ(y.item_id, x.item_id);
    EXPECT_EQ(y.room, x.room);
    EXPECT_EQ(count_b[x.id], count_a[x.id]) << x.name;
    EXPECT_NEAR(area_b[x.id], area_a[x.id], 1e-4 * std::max(area_a[x.id], 1e-3)) << x.name;
    EXPECT_EQ(y.bounds.empty(), x.bounds.empty());
    if (!x.bounds.empty()) {
      EXPECT_FLOAT_EQ(y.bounds.lo.y, x.bounds.lo.y) << x.name;
      EXPECT_FLOAT_EQ(y.bounds.hi.x, x.bounds.hi.x) << x.name;
    }
  }
  // Each triangle's material keeps its colour, opacity and texture; uvs survive the v flip.
  ASSERT_EQ(b.textures.size(), a.textures.size());
  for (size_t i = 0; i < a.textures.size(); ++i) {
    EXPECT_EQ(b.textures[i].width, a.textures[i].width);
    EXPECT_EQ(b.textures[i].rgb, a.textures[i].rgb) << a.textures[i].name;
  }
  // The round trip groups triangles by instance, then material: match them by instance order.
  std::vector<std::vector<size_t>> of_a(a.instances.size() + 1), of_b(b.instances.size() + 1);
  for (size_t t = 0; t < a.mesh.triangles.size(); ++t) {
    of_a[a.mesh.triangle_instance[t]].push_back(t);
    of_b[b.mesh.triangle_instance[t]].push_back(t);
  }
  size_t uv_checked = 0;
  for (size_t i = 1; i < of_a.size(); ++i) {
    // Written as one primitive per material, in material order, each in triangle order.
    std::stable_sort(of_a[i].begin(), of_a[i].end(), [&](size_t x, size_t y) {
      return a.mesh.triangle_material[x] < a.mesh.triangle_material[y];
    });
    ASSERT_EQ(of_a[i].size(), of_b[i].size()) << i;
    for (size_t k = 0; k < of_a[i].size(); ++k) {
      const size_t ta = of_a[i][k], tb = of_b[i][k];
      const Material &ma = a.materials[a.mesh.triangle_material[ta]],
                     &mb = b.materials[b.mesh.triangle_material[tb]];
      EXPECT_NEAR(mb.diffuse.x, ma.diffuse.x, 1e-6f);
      EXPECT_NEAR(mb.diffuse.z, ma.diffuse.z, 1e-6f);
      EXPECT_NEAR(mb.opacity, ma.opacity, 1e-6f);
      EXPECT_EQ(mb.texture, ma.texture);
      for (int c = 0; c < 3; ++c) {
        const uint32_t va = a.mesh.triangles[ta][c], vb = b.mesh.triangles[tb][c];
        EXPECT_EQ(b.mesh.positions[vb].x, a.mesh.positions[va].x);
        EXPECT_EQ(b.mesh.positions[vb].z, a.mesh.positions[va].z);
        EXPECT_NEAR(b.mesh.uvs[vb].y, a.mesh.uvs[va].y, 1e-5f);
        ++uv_checked;
      }
    }
  }
  EXPECT_EQ(uv_checked, 3 * a.mesh.triangles.size());
  ASSERT_EQ(b.rooms.size(), a.rooms.size());
  for (size_t r = 0; r < a.rooms.size(); ++r) {
    EXPECT_EQ(b.rooms[r].type, a.rooms[r].type);
    EXPECT_EQ(b.rooms[r].polygon.size(), a.rooms[r].polygon.size());
    EXPECT_NEAR(b.rooms[r].area, a.rooms[r].area, 1e-4f);
  }
}

// A GLB another tool wrote: a parent node turned a quarter turn about +Y and moved, its child
// scaled, one triangle each. Every node with a mesh is an instance without a category.
TEST(GlbScene, NodeTransformsAreApplied) {
  testing::TempDir dir("cow-glb-nodes");
  tinygltf::Model model;
  model.asset.version = "2.0";
  const std::vector<float> triangle = {0, 0, 0, 1, 0, 0, 0, 1, 0};
  model.buffers.emplace_back();
  model.buffers[0].data.resize(triangle.size() * 4);
  std::memcpy(model.buffers[0].data.data(), triangle.data(), triangle.size() * 4);
  tinygltf::BufferView view;
  view.buffer = 0;
  view.byteLength = triangle.size() * 4;
  model.bufferViews.push_back(view);
  tinygltf::Accessor positions;
  positions.bufferView = 0;
  positions.componentType = TINYGLTF_COMPONENT_TYPE_FLOAT;
  positions.type = TINYGLTF_TYPE_VEC3;
  positions.count = 3;
  positions.minValues = {0, 0, 0};
  positions.maxValues = {1, 1, 0};
  model.accessors.push_back(positions);
  tinygltf::Mesh mesh;
  mesh.name = "tri";
  tinygltf::Primitive prim;
  prim.attributes["POSITION"] = 0;
  prim.mode = TINYGLTF_MODE_TRIANGLES;
  mesh.primitives.push_back(prim);
  model.meshes.push_back(mesh);
  tinygltf::Node parent, child;
  parent.name = "parent";
  parent.mesh = 0;
  parent.translation = {10, 0, 0};
  const double h = std::sqrt(0.5);
  parent.rotation = {0, h, 0, h};  // +90 degrees about +Y: x -> -z
  parent.children = {1};
  child.name = "child";
  child.mesh = 0;
  child.scale = {2, 2, 2};
  model.nodes = {parent, child};
  tinygltf::Scene scene;
  scene.nodes = {0};
  model.scenes.push_back(scene);
  model.defaultScene = 0;
  const fs::path file = dir.path() / "nodes.glb";
  ASSERT_TRUE(
      tinygltf::TinyGLTF().WriteGltfSceneToFile(&model, file.string(), true, true, false, true));
  const Scene s = readGlb(file);
  EXPECT_EQ(s.name, "nodes");
  ASSERT_EQ(s.instances.size(), 2u);
  EXPECT_EQ(s.instances[0].name, "parent");
  EXPECT_EQ(s.instances[1].name, "child");
  EXPECT_EQ(s.instances[0].category, "");
  ASSERT_EQ(s.mesh.triangles.size(), 2u);
  const auto near = [](Vec3f p, Vec3f q) { return length(p - q) < 1e-5f; };
  // Parent: (1, 0, 0) -> (10, 0, -1); child: (1, 0, 0) * 2 -> (10, 0, -2), (0, 1, 0) -> (10, 2, 0).
  EXPECT_TRUE(near(s.mesh.positions[s.mesh.triangles[0][1]], {10, 0, -1}));
  EXPECT_TRUE(near(s.mesh.positions[s.mesh.triangles[1][1]], {10, 0, -2}));
  EXPECT_TRUE(near(s.mesh.positions[s.mesh.triangles[1][2]], {10, 2, 0}));
  EXPECT_EQ(s.mesh.triangle_instance[1], 2);

  // An index past the vertices names the mesh.
  tinygltf::Model bad = model;
  const std::vector<uint16_t> indices = {0, 1, 7};
  bad.buffers[0].data.resize(triangle.size() * 4 + 8);
  std::memcpy(bad.buffers[0].data.data() + triangle.size() * 4, indices.data(), 6);
  tinygltf::BufferView index_view;
  index_view.buffer = 0;
  index_view.byteOffset = triangle.size() * 4;
  index_view.byteLength = 6;
  bad.bufferViews.push_back(index_view);
  tinygltf::Accessor index_accessor;
  index_accessor.bufferView = 1;
  index_accessor.componentType = TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT;
  index_accessor.type = TINYGLTF_TYPE_SCALAR;
  index_accessor.count = 3;
  bad.accessors.push_back(index_accessor);
  bad.meshes[0].primitives[0].indices = 1;
  const fs::path bad_file = dir.path() / "bad.glb";
  ASSERT_TRUE(
      tinygltf::TinyGLTF().WriteGltfSceneToFile(&bad, bad_file.string(), true, true, false, true));
  EXPECT_EQ(errorOf(bad_file),
            bad_file.string() + ": mesh 'tri' primitive 0: index 7 beyond its vertices");
}

TEST(GlbScene, HM3DAnnotationsGiveTheInstancesAndCategories) {
  testing::TempDir dir("cow-glb-scan");
  const Catalog catalog = testing::testCatalog();
  const Scene house =
      buildScene(generateHouse(catalog, CategoryTable::load(), "habitat-like", "val", 1), catalog);
  const testing::Scan scan = testing::writeScan(house, dir.path());

  // Without the annotations: one instance per node, no categories.
  const Scene bare = readGlb(scan.glb);
  EXPECT_EQ(bare.name, "scan.basis");
  EXPECT_TRUE(std::all_of(bare.instances.begin(), bare.instances.end(),
                          [](const Instance& i) { return i.category.empty(); }));

  const std::optional<GlbAnnotations> beside = annotationsBeside(scan.glb);
  ASSERT_TRUE(beside.has_value());
  EXPECT_EQ(beside->objects, scan.annotations.objects);
  EXPECT_EQ(beside->mesh, scan.annotations.mesh);
  const Scene s = readGlb(scan.glb, beside);
  ASSERT_EQ(s.mesh.triangles.size(), house.mesh.triangles.size());
  ASSERT_EQ(s.instances.size(), house.instances.size());  // nothing left unannotated
  // The scan's triangles are the house's grouped by instance: compare the instance of each
  // triangle through the one writeGlb's order gives.
  std::vector<size_t> per_instance(house.instances.size() + 1, 0),
      per_scan(s.instances.size() + 1, 0);
  for (size_t t = 0; t < house.mesh.triangles.size(); ++t) {
    ++per_instance[house.mesh.triangle_instance[t]];
    ++per_scan[s.mesh.triangle_instance[t]];
  }
  EXPECT_EQ(per_scan, per_instance);
  size_t goals = 0;
  for (size_t i = 0; i < house.instances.size(); ++i) {
    const Instance &a = house.instances[i], &b = s.instances[i];
    EXPECT_EQ(b.category, a.category) << a.name << " " << b.name;
    if (a.category == "sofa") {
      EXPECT_EQ(b.name, "Couch");
    }
    goals += a.category.empty() ? 0 : 1;
    if (!a.bounds.empty()) {
      EXPECT_FLOAT_EQ(b.bounds.lo.x, a.bounds.lo.x) << a.name;
      EXPECT_FLOAT_EQ(b.bounds.hi.y, a.bounds.hi.y) << a.name;
    }
  }
  EXPECT_GT(goals, 20u);

  EXPECT_EQ(habitatCategoryOf("TV"), "tv_monitor");
  EXPECT_EQ(habitatCategoryOf("potted plant"), "plant");
  EXPECT_EQ(habitatCategoryOf("rug"), "floor");
  EXPECT_EQ(habitatCategoryOf("lamp"), "");
}

TEST(GlbScene, BadAnnotationsAreOneErrorNamingTheFileAndLine) {
  testing::TempDir dir("cow-glb-scan-bad");
  const Catalog catalog = testing::testCatalog();
  const testing::Scan scan =
      testing::writeScan(buildScene(testing::oneRoomShell(), catalog), dir.path());
  const auto error = [&](const std::string& text, bool mesh = true) {
    std::ofstream(scan.annotations.objects) << text;
    GlbAnnotations a = scan.annotations;
    if (!mesh) a.mesh = dir.path() / "none.semantic.glb";
    try {
      readGlb(scan.glb, a);
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  const std::string txt = scan.annotations.objects.string();
  EXPECT_EQ(error("Matterport annotations\n"),
            txt +
                ": not HM3D semantic annotations (the first line must be \"HM3D Semantic "
                "Annotations\")");
  EXPECT_EQ(error("HM3D Semantic Annotations\n1,FF0000,\"wall\",0\n2,FF00,\"floor\",0\n"),
            txt + ": line 3: the colour must be 6 hexadecimal digits");
  EXPECT_EQ(error("HM3D Semantic Annotations\n1,FF0000,wall,0\n"),
            txt + ": line 2: expected id,RRGGBB,\"category\",region");
  EXPECT_EQ(error("HM3D Semantic Annotations\n1,FF0000,\"wall\",0\n2,FF0000,\"floor\",0\n"),
            txt + ": line 3: colour FF0000 paints two objects");
  EXPECT_EQ(error("HM3D Semantic Annotations\n1,FF0000,\"wall\",0\n", false),
            (dir.path() / "none.semantic.glb").string() + ": no such GLB file");
  // A semantic mesh without vertex colours.
  GlbAnnotations plain = scan.annotations;
  plain.mesh = scan.glb;
  std::ofstream(scan.annotations.objects) << "HM3D Semantic Annotations\n1,FF0000,\"wall\",0\n";
  try {
    readGlb(scan.glb, plain);
    ADD_FAILURE() << "expected an error";
  } catch (const Error& e) {
    EXPECT_EQ(std::string(e.what()),
              scan.glb.string() + ": has no vertex colours (COLOR_0) to paint the objects");
  }
}

TEST(GlbScene, BrokenFilesAreOneErrorNamingTheFile) {
  testing::TempDir dir("cow-glb-bad");
  const Catalog catalog = testing::testCatalog();
  const Scene scene = buildScene(testing::oneRoomShell(), catalog);
  const fs::path good = dir.path() / "good.glb";
  writeGlb(scene, good);
  EXPECT_EQ(readGlb(good).mesh.triangles.size(), scene.mesh.triangles.size());

  const fs::path truncated = dir.path() / "truncated.glb";
  fs::copy_file(good, truncated);
  fs::resize_file(truncated, fs::file_size(good) / 2);
  const fs::path text = dir.path() / "text.glb";
  std::ofstream(text) << "not a model";
  for (const fs::path& p : {truncated, text, dir.path() / "missing.glb"}) {
    const std::string e = errorOf(p);
    EXPECT_EQ(e.rfind(p.string() + ": ", 0), 0u) << e;
    EXPECT_EQ(e.find('\n'), std::string::npos) << e;
  }
  EXPECT_EQ(errorOf(dir.path() / "missing.glb"),
            (dir.path() / "missing.glb").string() + ": no such GLB file");
}

}  // namespace
}  // namespace cow
