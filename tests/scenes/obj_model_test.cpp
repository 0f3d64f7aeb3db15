// Tests of the OBJ + MTL reader and the fitting on hand-made models in hand-made zips.
#include "scenes/obj_model.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <random>

#include "engine/error.hpp"
#include "engine/log.hpp"
#include "tests/scenes/zip_fixture.hpp"

namespace cow {
namespace {

namespace fs = std::filesystem;

// A 2 x 2 x 2 cube centred on (5, 5, 5), in quads: top face in object "top", the rest in group
// "rest". Faces use absolute, negative and v//vn indices.
const char* kCubeObj = R"(# a cube
mtllib wrong_name.mtl
v 4 4 4
v 6 4 4
v 6 6 4
v 4 6 4
v 4 4 6
v 6 4 6
v 4 6 6
v 6 6 6
vt 0 0
vt 1 0
vt 1 1
vt 0 1
o top
usemtl red
f 4/1 7/2 8/3 3/4
g rest
usemtl blue
f 1 2 6 5
f 1//1 4//1 3//1 2//1
f -4 -3 -1 -2
usemtl white
f 1 5 7 4
usemtl green
f 2 3 8 6
l 1 2
)";

const char* kMtl = R"(newmtl red
Kd 1 0 0
map_Kd -bm 0.5 textures\tile.bmp
newmtl blue
Kd 0 0 1
d 0.5
map_Kd C:/Users/someone/missing.png
newmtl green
Kd 0 1 0
Tr 0.25
map_Kd -s 2 2 -clamp on TEXTURES/tile.bmp
)";

class ObjModelTest : public ::testing::Test {
 protected:
  void SetUp() override {
    path_ = fs::temp_directory_path() / ("cow-obj-test-" + std::to_string(::getpid()) + ".zip");
    // A 2 x 1 texture: red on the left, blue on the right.
    const std::string bmp = testing::makeBmp(2, 1, {255, 0, 0, 0, 0, 255});
    std::vector<uint8_t> big(1024 * 600 * 3, 128);
    testing::writeStoredZip(
        path_,
        {{"models/cube/cube.obj", kCubeObj},
         {"models/cube/the_only.mtl", kMtl},
         {"models/cube/textures/tile.bmp", bmp},
         {"models/big/big.obj", "mtllib big.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl b\nf 1 2 3\n"},
         {"models/big/big.mtl", "newmtl b\nmap_Kd big.bmp\n"},
         {"models/big/big.bmp", testing::makeBmp(1024, 600, big)},
         {"models/lines/lines.obj", "v 0 0 0\nv 1 1 1\nl 1 2\n"},
         {"models/fwd/fwd.obj",
          "v 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl white\nf 1/1 2/2 3/3\nf 1 2 9\nvt 0 0\n"
          "vt 0.5 0\nvt 0 0.5\n"}});
    zip_ = std::make_unique<ZipArchive>(path_);
  }
  void TearDown() override {
    zip_.reset();
    fs::remove(path_);
  }

  static CatalogItem item(const std::string& model, float w, float h, float d) {
    CatalogItem it;
    it.id = "test#" + model;
    it.catalog = "test.zip";
    it.model = model;
    it.width_cm = w;
    it.height_cm = h;
    it.depth_cm = d;
    return it;
  }

  static Aabb bounds(const Model& m) {
    Aabb box;
    for (const Vec3f& p : m.positions) box.extend(p);
    return box;
  }

  static const Material& material(const Model& m, const std::string& name) {
    for (const Material& mat : m.materials) {
      if (mat.name == name) return mat;
    }
    ADD_FAILURE() << "no material " << name;
    return m.materials.front();
  }

  fs::path path_;
  std::unique_ptr<ZipArchive> zip_;
};

TEST_F(ObjModelTest, CubeIsTriangulatedAndFitted) {
  const Model m = loadObjModel(*zip_, item("models/cube/cube.obj", 100, 50, 20));
  EXPECT_EQ(m.triangles.size(), 12u);  // 6 quads
  const Aabb box = bounds(m);
  EXPECT_FLOAT_EQ(box.lo.x, -0.5f);
  EXPECT_FLOAT_EQ(box.hi.x, 0.5f);
  EXPECT_FLOAT_EQ(box.lo.y, 0.0f);
  EXPECT_FLOAT_EQ(box.hi.y, 0.5f);
  EXPECT_FLOAT_EQ(box.lo.z, -0.1f);
  EXPECT_FLOAT_EQ(box.hi.z, 0.1f);
  // Every triangle of a convex solid's fan has a non-zero area.
  for (const auto& t : m.triangles) {
    const Vec3f n =
        cross(m.positions[t[1]] - m.positions[t[0]], m.positions[t[2]] - m.positions[t[0]]);
    EXPECT_GT(length(n), 1e-6f);
  }
  ASSERT_EQ(m.uvs.size(), m.positions.size());
}

TEST_F(ObjModelTest, GroupsAndMaterialsPerTriangle) {
  const Model m = loadObjModel(*zip_, item("models/cube/cube.obj", 100, 100, 100));
  ASSERT_EQ(m.group_names, (std::vector<std::string>{"top", "rest"}));
  EXPECT_EQ(std::count(m.triangle_group.begin(), m.triangle_group.end(), 0), 2);
  EXPECT_EQ(std::count(m.triangle_group.begin(), m.triangle_group.end(), 1), 10);
  ASSERT_EQ(m.materials.size(), 4u);
  // The top face (y = 6 before fitting, so y = 1 m after) is red.
  for (size_t i = 0; i < m.triangles.size(); ++i) {
    const bool top = m.triangle_group[i] == 0;
    EXPECT_EQ(m.materials[m.triangle_material[i]].name == "red", top) << i;
    if (top) {
      for (const uint32_t v : m.triangles[i]) EXPECT_FLOAT_EQ(m.positions[v].y, 1.0f);
    }
  }
}

TEST_F(ObjModelTest, MtlFallbackTexturesAndKd) {
  // The mtllib name is wrong: the folder's only .mtl is used.
  const Model m = loadObjModel(*zip_, item("models/cube/cube.obj", 100, 100, 100));
  const Material& red = material(m, "red");
  EXPECT_EQ(red.diffuse.x, 1.0f);
  EXPECT_EQ(red.diffuse.y, 0.0f);
  ASSERT_GE(red.texture, 0);  // "textures\tile.bmp" after the -bm option, relative to the OBJ
  const Texture& tex = m.textures[red.texture];
  ASSERT_EQ(tex.width, 2);
  ASSERT_EQ(tex.height, 1);
  EXPECT_EQ(std::vector<uint8_t>(tex.rgb.begin(), tex.rgb.end()),
            (std::vector<uint8_t>{255, 0, 0, 0, 0, 255}));  // RGB order, not OpenCV's BGR
  const Material& blue = material(m, "blue");
  EXPECT_EQ(blue.texture, -1);  // missing texture: Kd stays
  EXPECT_EQ(blue.diffuse.z, 1.0f);
  EXPECT_EQ(blue.opacity, 0.5f);
  // Options before the name: two numbers for -s, one word for -clamp; case-insensitive.
  const Material& green = material(m, "green");
  EXPECT_EQ(green.texture, red.texture);  // the same image is decoded once
  EXPECT_EQ(green.opacity, 0.75f);        // Tr is 1 - d
  // "white" is not in the MTL: the built-in colour of that name, near white.
  const Material& white = material(m, "white");
  EXPECT_EQ(white.texture, -1);
  EXPECT_GT(white.diffuse.x, 0.9f);
  EXPECT_GT(white.diffuse.z, 0.9f);
}

TEST_F(ObjModelTest, TexCoordsFollowCorners) {
  const Model m = loadObjModel(*zip_, item("models/cube/cube.obj", 100, 100, 100));
  // Top face corners 4/1 7/2 8/3 3/4: the corner at OBJ vertex 8 (max x, max z) has uv (1, 1).
  bool found = false;
  for (size_t i = 0; i < m.positions.size(); ++i) {
    const Vec3f p = m.positions[i];
    if (p.y == 1.0f && p.x == 0.5f && p.z == 0.5f && m.uvs[i].x == 1.0f && m.uvs[i].y == 1.0f) {
      found = true;
    }
  }
  EXPECT_TRUE(found);
}

TEST_F(ObjModelTest, BigTexturesAreDownscaled) {
  const Model m = loadObjModel(*zip_, item("models/big/big.obj", 10, 10, 10));
  ASSERT_EQ(m.textures.size(), 1u);
  EXPECT_EQ(m.textures[0].width, 512);
  EXPECT_EQ(m.textures[0].height, 300);  // aspect kept: 1024 x 600 halved
  EXPECT_EQ(m.textures[0].rgb[0], 128);
  // A flat triangle keeps zero thickness along Z instead of dividing by zero.
  const Aabb box = bounds(m);
  EXPECT_FLOAT_EQ(box.size().z, 0.0f);
  EXPECT_FLOAT_EQ(box.size().x, 0.1f);
}

TEST_F(ObjModelTest, ForwardTexCoordsAndBadIndices) {
  // vt lines after the faces still resolve; the face naming vertex 9 of 3 is skipped.
  const Model m = loadObjModel(*zip_, item("models/fwd/fwd.obj", 10, 10, 10));
  ASSERT_EQ(m.triangles.size(), 1u);
  float max_u = 0;
  for (const Vec2f& uv : m.uvs) max_u = std::max(max_u, uv.x);
  EXPECT_EQ(max_u, 0.5f);
}

TEST_F(ObjModelTest, ModelRotationThenFit) {
  // A quarter turn about Y: v' = (z, y, -x). The unrotated cube's top face stays on top; the
  // OBJ's +X side (vertices 2, 3, 6, 8) ends on -Z.
  CatalogItem it = item("models/cube/cube.obj", 30, 20, 10);
  it.model_rotation = {0, 0, 1, 0, 1, 0, -1, 0, 0};
  const Model m = loadObjModel(*zip_, it);
  const Aabb box = bounds(m);
  EXPECT_NEAR(box.size().x, 0.3f, 1e-6f);
  EXPECT_NEAR(box.size().y, 0.2f, 1e-6f);
  EXPECT_NEAR(box.size().z, 0.1f, 1e-6f);
  const Material& red = material(m, "red");
  const int32_t red_index = static_cast<int32_t>(&red - m.materials.data());
  // The red top face (y = 6 in the OBJ) is still the top: y is unchanged by the turn.
  for (size_t i = 0; i < m.triangles.size(); ++i) {
    if (m.triangle_material[i] != red_index) continue;
    for (const uint32_t v : m.triangles[i]) EXPECT_NEAR(m.positions[v].y, 0.2f, 1e-6f);
  }
  // The green face f 2 3 8 6 is the OBJ's x = 6 side: after v' = (z, y, -x) it is at min z.
  const auto& t = m.triangles.back();
  for (const uint32_t v : t) EXPECT_NEAR(m.positions[v].z, -0.05f, 1e-6f);
}

TEST_F(ObjModelTest, NoFacesOrNoFileIsAnError) {
  try {
    loadObjModel(*zip_, item("models/lines/lines.obj", 10, 10, 10));
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_EQ(e.where(), "test#models/lines/lines.obj");
  }
  EXPECT_THROW(loadObjModel(*zip_, item("models/none/none.obj", 10, 10, 10)), Error);
}

TEST(ObjModel, DecodeTextureRejectsJunk) {
  EXPECT_EQ(decodeTexture("junk", "not an image").width, 0);
  EXPECT_EQ(decodeTexture("empty", "").width, 0);
}

}  // namespace
}  // namespace cow

namespace cow {
namespace {

// Damaged OBJ and MTL text (bytes replaced, lines cut) loads or raises cow::Error, never
// crashes or returns indices out of range. Fixed seed.
TEST(ObjModel, DamagedTextNeverCrashes) {
  const fs::path path =
      fs::temp_directory_path() / ("cow-obj-fuzz-" + std::to_string(::getpid()) + ".zip");
  const LogLevel saved = logLevel();
  setLogLevel(LogLevel::kQuiet);  // damaged files warn a lot; the assertions are what count
  std::mt19937 rng(1234);
  const std::string alphabet = "0123456789 -+./\n\tvfgo#eE";
  int loaded = 0;
  for (int round = 0; round < 120; ++round) {
    std::string obj = kCubeObj, mtl = kMtl;
    std::string& target = round % 3 == 0 ? mtl : obj;
    const int edits = 1 + static_cast<int>(rng() % 6);
    for (int e = 0; e < edits; ++e) {
      const size_t at = rng() % target.size();
      if (rng() % 4 == 0) {
        target.resize(at);  // a cut file
        if (target.empty()) target = "v";
      } else {
        target[at] = alphabet[rng() % alphabet.size()];
      }
    }
    testing::writeStoredZip(path, {{"m/cube.obj", obj}, {"m/x.mtl", mtl}});
    const ZipArchive zip(path);
    CatalogItem it;
    it.id = "fuzz#" + std::to_string(round);
    it.model = "m/cube.obj";
    it.width_cm = it.height_cm = it.depth_cm = 10;
    try {
      const Model m = loadObjModel(zip, it);
      ++loaded;
      ASSERT_EQ(m.uvs.size(), m.positions.size());
      ASSERT_EQ(m.triangle_material.size(), m.triangles.size());
      ASSERT_EQ(m.triangle_group.size(), m.triangles.size());
      for (size_t i = 0; i < m.triangles.size(); ++i) {
        for (const uint32_t v : m.triangles[i]) ASSERT_LT(v, m.positions.size());
        ASSERT_LT(static_cast<size_t>(m.triangle_material[i]), m.materials.size());
        ASSERT_LT(static_cast<size_t>(m.triangle_group[i]), m.group_names.size());
      }
      for (const Material& mat : m.materials) {
        ASSERT_LT(mat.texture, static_cast<int32_t>(m.textures.size()));
      }
    } catch (const Error& e) {
      EXPECT_EQ(e.where(), it.id);
    }
  }
  setLogLevel(saved);
  EXPECT_GT(loaded, 20);  // most damage leaves some faces
  fs::remove(path);
}

}  // namespace
}  // namespace cow
