// Tests of the Sweet Home 3D catalog reader and model cache on the installed Debian package
// (sweethome3d-furniture and the jar extracted by tools/setup.sh).
#include "scenes/catalog.hpp"
#include "tests/support/test_support.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <map>
#include <thread>

#include "engine/error.hpp"
#include "scenes/model_cache.hpp"
#include "scenes/obj_model.hpp"
#include "scenes/zip_archive.hpp"

namespace cow {
namespace {

namespace fs = std::filesystem;

const fs::path kFurnitureDir = "/usr/share/sweethome3d/furniture";

using testing::TempDir;

// Item metadata only: shared by the tests that load no model.
const Catalog& installedCatalog() {
  static const Catalog catalog = [] {
    CatalogPaths paths;
    paths.cache_dir = "/dev/null/no-model-cache";
    return Catalog::open(paths);
  }();
  return catalog;
}

Catalog openWithCache(const fs::path& cache) {
  CatalogPaths paths;
  paths.cache_dir = cache;
  return Catalog::open(paths);
}

Aabb bounds(const Model& model) {
  Aabb box;
  for (const Vec3f& p : model.positions) box.extend(p);
  return box;
}

int groupIndex(const Model& model, const std::string& name) {
  for (size_t i = 0; i < model.group_names.size(); ++i) {
    if (model.group_names[i] == name) return static_cast<int>(i);
  }
  return -1;
}

const Material* materialNamed(const Model& model, const std::string& name) {
  for (const Material& m : model.materials) {
    if (m.name == name) return &m;
  }
  return nullptr;
}

TEST(Catalog, CountsPerCatalog) {
  std::map<std::string, int> counts;
  for (const CatalogItem& item : installedCatalog().items()) ++counts[item.catalog];
  EXPECT_EQ(counts["BlendSwap-CC-0.sh3f"], 175);
  EXPECT_EQ(counts["BlendSwap-CC-BY.sh3f"], 135);
  EXPECT_EQ(counts["KatorLegaz.sh3f"], 90);
  EXPECT_EQ(counts["Reallusion.sh3f"], 25);
  EXPECT_EQ(counts["Scopia.sh3f"], 395);
  EXPECT_EQ(counts["sweethome3d.jar"], 100);
  EXPECT_GE(counts["procedural"], 1);
}

TEST(Catalog, ItemIdsAreUniqueAndFindable) {
  const Catalog& catalog = installedCatalog();
  for (const CatalogItem& item : catalog.items()) {
    const CatalogItem* found = catalog.find(item.id);
    ASSERT_NE(found, nullptr) << item.id;
    EXPECT_EQ(found, &item) << item.id;
    EXPECT_FALSE(item.model.empty() && item.catalog != "procedural") << item.id;
    EXPECT_NE(item.model.front(), '/') << item.id;
  }
  EXPECT_EQ(catalog.find("Scopia#noSuchThing"), nullptr);
  EXPECT_EQ(catalog.model("Scopia#noSuchThing"), nullptr);
}

TEST(Catalog, ChairValuesFromProperties) {
  const CatalogItem* chair = installedCatalog().find("Scopia#chair");
  ASSERT_NE(chair, nullptr);
  EXPECT_EQ(chair->name, "Chair");
  EXPECT_EQ(chair->catalog, "Scopia.sh3f");
  EXPECT_EQ(chair->model, "scopia/chair/chair.obj");
  EXPECT_FLOAT_EQ(chair->width_cm, 42.0f);
  EXPECT_FLOAT_EQ(chair->height_cm, 88.0f);
  EXPECT_FLOAT_EQ(chair->depth_cm, 47.4f);
  // Scopia#bathroom3 (the first item of Scopia.sh3f) has elevation 42 and is not movable.
  const CatalogItem* basin = installedCatalog().find("Scopia#bathroom3");
  ASSERT_NE(basin, nullptr);
  EXPECT_FLOAT_EQ(basin->elevation_cm, 42.0f);
  EXPECT_EQ(basin->movable, 0);
  EXPECT_EQ(basin->door_or_window, 0);
  EXPECT_EQ(basin->category, "Bathroom");
}

TEST(Catalog, NonAsciiNamesDecoded) {
  // "Bill 10\u20ac" in the properties: the euro sign must arrive as UTF-8.
  int euros = 0;
  for (const CatalogItem& item : installedCatalog().items()) {
    euros += item.name.find("\xe2\x82\xac") != std::string::npos;
  }
  EXPECT_GE(euros, 3);
}

TEST(Catalog, ModelRotationParsed) {
  const CatalogItem* iphone = installedCatalog().find("Blend Swap CC-0#iphone");
  ASSERT_NE(iphone, nullptr);
  EXPECT_EQ(iphone->model_rotation, (std::array<float, 9>{1, 0, 0, 0, 0, 1, 0, -1, 0}));
  int rotated = 0;
  for (const CatalogItem& item : installedCatalog().items()) {
    const auto& m = item.model_rotation;
    if (m == std::array<float, 9>{1, 0, 0, 0, 1, 0, 0, 0, 1}) continue;
    ++rotated;
    for (int r = 0; r < 3; ++r) {  // rows of a rotation are unit vectors
      const float n =
          m[3 * r] * m[3 * r] + m[3 * r + 1] * m[3 * r + 1] + m[3 * r + 2] * m[3 * r + 2];
      EXPECT_NEAR(n, 1.0f, 1e-3f) << item.id;
    }
  }
  EXPECT_GE(rotated, 30);  // 35 modelRotation keys, a few of them the identity
}

TEST(Catalog, DefaultTextures) {
  const Catalog& catalog = installedCatalog();
  const auto& textures = catalog.textures();
  ASSERT_EQ(textures.size(), 26u);
  int floors = 0, walls = 0;
  for (const auto& t : textures) {
    floors += t.category == "Floor";
    walls += t.category == "Wall";
    EXPECT_GT(t.width_m, 0.0f);
    EXPECT_GT(t.height_m, 0.0f);
  }
  EXPECT_EQ(floors, 12);
  EXPECT_EQ(walls, 11);
  EXPECT_EQ(textures[0].id, "eTeks#woodenFloor");
  EXPECT_FLOAT_EQ(textures[0].width_m, 0.425f);
  const auto image = catalog.texture("eTeks#woodenFloor");
  ASSERT_NE(image, nullptr);
  EXPECT_GT(image->width, 0);
  EXPECT_LE(image->width, 512);
  EXPECT_LE(image->height, 512);
  EXPECT_EQ(image->rgb.size(), static_cast<size_t>(image->width) * image->height * 3);
  EXPECT_EQ(catalog.texture("eTeks#woodenFloor"), image);  // loaded once
  EXPECT_EQ(catalog.texture("eTeks#noSuchTexture"), nullptr);
}

TEST(Catalog, MissingFurnitureDirIsAnError) {
  CatalogPaths paths;
  paths.furniture_dir = "/nonexistent/cow/furniture";
  try {
    Catalog::open(paths);
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_EQ(e.where(), "/nonexistent/cow/furniture");
    EXPECT_NE(std::string(e.what()).find("tools/setup.sh"), std::string::npos);
  }
}

TEST(Catalog, MissingJarIsAnError) {
  CatalogPaths paths;
  paths.application_jar = "/nonexistent/cow/sweethome3d.jar";
  try {
    Catalog::open(paths);
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_EQ(e.where(), "/nonexistent/cow/sweethome3d.jar");
    EXPECT_NE(std::string(e.what()).find("tools/setup.sh"), std::string::npos);
  }
}

TEST(Catalog, TruncatedZipIsAnErrorNamingIt) {
  TempDir dir;
  const fs::path copy = dir.path() / "KatorLegaz.sh3f";
  {
    std::ifstream in(kFurnitureDir / "KatorLegaz.sh3f", std::ios::binary);
    std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    ASSERT_GT(bytes.size(), 1000u);
    std::ofstream out(copy, std::ios::binary);
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size() / 2));
  }
  CatalogPaths paths;
  paths.furniture_dir = dir.path();
  paths.cache_dir = dir.path() / "cache";
  try {
    Catalog::open(paths);
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_EQ(e.where(), copy.string());
  }
}

TEST(Catalog, ChairFittedToItsSize) {
  TempDir cache;
  const Catalog catalog = openWithCache(cache.path());
  const auto chair = catalog.model("Scopia#chair");
  ASSERT_NE(chair, nullptr);
  EXPECT_EQ(chair->item_id, "Scopia#chair");
  const Aabb box = bounds(*chair);
  EXPECT_NEAR(box.size().x, 0.420f, 1e-3f);
  EXPECT_NEAR(box.size().y, 0.880f, 1e-3f);
  EXPECT_NEAR(box.size().z, 0.474f, 1e-3f);
  EXPECT_NEAR(box.lo.y, 0.0f, 1e-6f);
  EXPECT_NEAR(box.centre().x, 0.0f, 1e-5f);
  EXPECT_NEAR(box.centre().z, 0.0f, 1e-5f);
  ASSERT_EQ(chair->uvs.size(), chair->positions.size());
  ASSERT_EQ(chair->triangle_material.size(), chair->triangles.size());
  ASSERT_EQ(chair->triangle_group.size(), chair->triangles.size());
  // chair.obj: 888 faces, two objects, two materials; fusta_taula has map_Kd wood_bump.jpg.
  EXPECT_GE(chair->triangles.size(), 888u);
  EXPECT_EQ(chair->group_names.size(), 2u);
  EXPECT_GE(groupIndex(*chair, "chair.004_Cube.012"), 0);
  const Material* wood = materialNamed(*chair, "fusta_taula");
  ASSERT_NE(wood, nullptr);
  ASSERT_GE(wood->texture, 0);
  const Texture& texture = chair->textures[wood->texture];
  EXPECT_GT(texture.width, 0);
  EXPECT_LE(std::max(texture.width, texture.height), 512);
  EXPECT_NEAR(wood->diffuse.x, 0.1117f, 1e-5f);  // Kd 0.111700 in chair.mtl
  const Material* cushion = materialNamed(*chair, "coixi_cadira");
  ASSERT_NE(cushion, nullptr);
  EXPECT_EQ(cushion->texture, -1);
  EXPECT_NEAR(cushion->diffuse.y, 0.719253f, 1e-5f);
  for (const auto& t : chair->triangles) {
    for (const uint32_t v : t) ASSERT_LT(v, chair->positions.size());
  }
  EXPECT_EQ(catalog.model("Scopia#chair"), chair);  // loaded once
}

TEST(Catalog, ModelRotationApplied) {
  // The iPhone's OBJ lies in its XZ plane... and stands after M = [1 0 0; 0 0 1; 0 -1 0]:
  // v' = (x, z, -y). Fit the same OBJ without rotation to the swapped box (Y <-> Z), then every
  // rotated vertex must be (x, z + H/2, -y + D/2) of the unrotated one.
  TempDir cache;
  const Catalog catalog = openWithCache(cache.path());
  const CatalogItem* item = catalog.find("Blend Swap CC-0#iphone");
  ASSERT_NE(item, nullptr);
  const auto rotated = catalog.model(item->id);
  ASSERT_NE(rotated, nullptr);
  CatalogItem plain = *item;
  plain.model_rotation = {1, 0, 0, 0, 1, 0, 0, 0, 1};
  plain.height_cm = item->depth_cm;
  plain.depth_cm = item->height_cm;
  const ZipArchive zip(kFurnitureDir / item->catalog);
  const Model unrotated = loadObjModel(zip, plain);
  ASSERT_EQ(unrotated.positions.size(), rotated->positions.size());
  const float h = item->height_cm / 100.0f, d = item->depth_cm / 100.0f;
  for (size_t i = 0; i < unrotated.positions.size(); ++i) {
    const Vec3f p = unrotated.positions[i];
    const Vec3f q = rotated->positions[i];
    ASSERT_NEAR(q.x, p.x, 1e-5f) << i;
    ASSERT_NEAR(q.y, p.z + 0.5f * h, 1e-5f) << i;
    ASSERT_NEAR(q.z, -p.y + 0.5f * d, 1e-5f) << i;
  }
  const Aabb box = bounds(*rotated);
  EXPECT_NEAR(box.size().x, 0.058f, 1e-4f);
  EXPECT_NEAR(box.size().y, 0.009f, 1e-4f);
  EXPECT_NEAR(box.size().z, 0.115f, 1e-4f);
}

TEST(Catalog, MissingTextureFallsBackToKd) {
  // tubular_chair.mtl: material black_cuir_cuir.jpg, Kd 0.040102, map_Kd cuir.jpg (not shipped).
  TempDir cache;
  const Catalog catalog = openWithCache(cache.path());
  const auto chair = catalog.model("Scopia#tubular_chair");
  ASSERT_NE(chair, nullptr);
  const Material* leather = materialNamed(*chair, "black_cuir_cuir.jpg");
  ASSERT_NE(leather, nullptr);
  EXPECT_EQ(leather->texture, -1);
  EXPECT_NEAR(leather->diffuse.x, 0.040102f, 1e-6f);
  EXPECT_NEAR(leather->diffuse.z, 0.040102f, 1e-6f);
}

TEST(Catalog, WrongMtlNameFallsBackToTheFolderMtl) {
  // kids_shelves.obj names kids_shelves_sh3d.mtl; the folder has kids_shelves.mtl with
  // white_wood Kd 0.8 0.8 0.8 (the built-in fallback colour of that name is not grey).
  TempDir cache;
  const Catalog catalog = openWithCache(cache.path());
  const auto shelves = catalog.model("Scopia#kids_shelves");
  ASSERT_NE(shelves, nullptr);
  const Material* wood = materialNamed(*shelves, "white_wood");
  ASSERT_NE(wood, nullptr);
  EXPECT_FLOAT_EQ(wood->diffuse.x, 0.8f);
  EXPECT_FLOAT_EQ(wood->diffuse.y, 0.8f);
  EXPECT_FLOAT_EQ(wood->diffuse.z, 0.8f);
}

TEST(Catalog, SofaCushionGroups) {
  TempDir cache;
  const Catalog catalog = openWithCache(cache.path());
  const auto sofa = catalog.model("Scopia#clear_sofa");
  ASSERT_NE(sofa, nullptr);
  for (const char* name :
       {"cushion_clear1_Cube.004", "cushion_clear2_Cube.006", "cushion_clear3_Cube.007",
        "cushion_dark2_Cube.005", "cushion_dark_Cube.028"}) {
    const int g = groupIndex(*sofa, name);
    ASSERT_GE(g, 0) << name;
    const auto count = std::count(sofa->triangle_group.begin(), sofa->triangle_group.end(), g);
    EXPECT_GT(count, 0) << name;
    EXPECT_LT(static_cast<size_t>(count), sofa->triangles.size()) << name;
  }
}

TEST(Catalog, DefaultCatalogModelUsesBuiltinMaterials) {
  // The jar's OBJs have no mtllib: named materials get the built-in colours, bounds still fit.
  TempDir cache;
  const Catalog catalog = openWithCache(cache.path());
  const CatalogItem* item = catalog.find("eTeks#bookcase");
  ASSERT_NE(item, nullptr);
  EXPECT_EQ(item->catalog, "sweethome3d.jar");
  const auto bookcase = catalog.model(item->id);
  ASSERT_NE(bookcase, nullptr);
  const Aabb box = bounds(*bookcase);
  EXPECT_NEAR(box.size().x, item->width_cm / 100.0f, 1e-3f);
  EXPECT_NEAR(box.size().y, item->height_cm / 100.0f, 1e-3f);
  EXPECT_NEAR(box.size().z, item->depth_cm / 100.0f, 1e-3f);
  ASSERT_FALSE(bookcase->materials.empty());
  // Two different material names get two different colours.
  if (bookcase->materials.size() >= 2) {
    const Vec3f a = bookcase->materials[0].diffuse, b = bookcase->materials[1].diffuse;
    EXPECT_TRUE(a.x != b.x || a.y != b.y || a.z != b.z);
  }
}

// Divergence theorem: sum of det(a, b, c) / 6 over the triangles of a closed mesh, positive
// when the triangles face outwards.
double signedVolume(const Model& model) {
  double v = 0;
  for (const auto& t : model.triangles) {
    const Vec3f a = model.positions[t[0]], b = model.positions[t[1]], c = model.positions[t[2]];
    v += dot(a, cross(b, c)) / 6.0;
  }
  return v;
}

TEST(Catalog, ProceduralApple) {
  TempDir cache;
  const Catalog catalog = openWithCache(cache.path());
  const auto apple = catalog.model("cow#apple");
  ASSERT_NE(apple, nullptr);
  const Aabb box = bounds(*apple);
  EXPECT_NEAR(box.size().x, 0.080f, 1e-4f);
  EXPECT_NEAR(box.size().y, 0.075f, 1e-4f);  // upright
  EXPECT_NEAR(box.size().z, 0.080f, 1e-4f);
  EXPECT_NEAR(box.lo.y, 0.0f, 1e-6f);
  // An ellipsoid of that box holds 4/3 pi 4 4 3.75 = 251 cm^3; an apple is fuller at the
  // shoulders and hollow at the dimples: within 20% of it, and below the box's 480 cm^3.
  const double volume = signedVolume(*apple);
  EXPECT_GT(volume, 0.8 * 251e-6);
  EXPECT_LT(volume, 1.2 * 251e-6);
}

TEST(Catalog, ProceduralBaseballBat) {
  TempDir cache;
  const Catalog catalog = openWithCache(cache.path());
  const CatalogItem* bat = catalog.find("cow#baseballBat");
  ASSERT_NE(bat, nullptr);
  EXPECT_EQ(bat->catalog, "procedural");
  const auto model = catalog.model("cow#baseballBat");
  ASSERT_NE(model, nullptr);
  const Aabb box = bounds(*model);
  EXPECT_NEAR(box.size().x, 0.84f, 1e-3f);  // lying along X
  EXPECT_NEAR(box.size().y, 0.07f, 1e-3f);
  EXPECT_NEAR(box.size().z, 0.07f, 1e-3f);
  EXPECT_NEAR(box.lo.y, 0.0f, 1e-6f);
  EXPECT_NEAR(box.centre().x, 0.0f, 1e-5f);
  EXPECT_NEAR(box.centre().z, 0.0f, 1e-5f);
  // Thicker at the barrel (x > 0) than at the handle: the handle is ~2.5-3 cm.
  float handle = 0, barrel = 0;
  for (const Vec3f& p : model->positions) {
    const float r = std::hypot(p.y - 0.035f, p.z);
    if (std::abs(p.x + 0.10f) < 0.05f) handle = std::max(handle, r);
    if (std::abs(p.x - 0.30f) < 0.05f) barrel = std::max(barrel, r);
  }
  EXPECT_LT(2 * handle, 0.035f);
  EXPECT_GT(2 * barrel, 0.065f);
  // Outward winding: the signed volume of the closed surface is positive, and less than the
  // box's; a bat fills roughly a third of its box.
  const double volume = signedVolume(*model);
  EXPECT_GT(volume, 0.2 * 0.84 * 0.07 * 0.07);
  EXPECT_LT(volume, 0.6 * 0.84 * 0.07 * 0.07);
  EXPECT_EQ(model->materials.size(), 1u);
  EXPECT_EQ(model->triangle_group.size(), model->triangles.size());
}

void expectSameModel(const Model& a, const Model& b) {
  EXPECT_EQ(a.item_id, b.item_id);
  ASSERT_EQ(a.positions.size(), b.positions.size());
  for (size_t i = 0; i < a.positions.size(); ++i) {
    ASSERT_EQ(a.positions[i].x, b.positions[i].x);
    ASSERT_EQ(a.positions[i].y, b.positions[i].y);
    ASSERT_EQ(a.positions[i].z, b.positions[i].z);
    ASSERT_EQ(a.uvs[i].x, b.uvs[i].x);
    ASSERT_EQ(a.uvs[i].y, b.uvs[i].y);
  }
  EXPECT_EQ(a.triangles, b.triangles);
  EXPECT_EQ(a.triangle_material, b.triangle_material);
  EXPECT_EQ(a.triangle_group, b.triangle_group);
  EXPECT_EQ(a.group_names, b.group_names);
  ASSERT_EQ(a.materials.size(), b.materials.size());
  for (size_t i = 0; i < a.materials.size(); ++i) {
    EXPECT_EQ(a.materials[i].name, b.materials[i].name);
    EXPECT_EQ(a.materials[i].diffuse.x, b.materials[i].diffuse.x);
    EXPECT_EQ(a.materials[i].texture, b.materials[i].texture);
    EXPECT_EQ(a.materials[i].opacity, b.materials[i].opacity);
  }
  ASSERT_EQ(a.textures.size(), b.textures.size());
  for (size_t i = 0; i < a.textures.size(); ++i) {
    EXPECT_EQ(a.textures[i].name, b.textures[i].name);
    EXPECT_EQ(a.textures[i].width, b.textures[i].width);
    EXPECT_EQ(a.textures[i].height, b.textures[i].height);
    EXPECT_EQ(a.textures[i].rgb, b.textures[i].rgb);
  }
}

std::vector<fs::path> cacheFiles(const fs::path& dir) {
  std::vector<fs::path> files;
  for (const auto& e : fs::recursive_directory_iterator(dir)) {
    if (e.is_regular_file()) files.push_back(e.path());
  }
  return files;
}

TEST(Catalog, CacheRoundTripEqualsFreshParse) {
  TempDir cache;
  const std::string id = "Scopia#chair";
  std::shared_ptr<const Model> fresh;
  {
    const Catalog catalog = openWithCache(cache.path());
    fresh = catalog.model(id);
    ASSERT_NE(fresh, nullptr);
  }
  const auto files = cacheFiles(cache.path());
  ASSERT_EQ(files.size(), 1u);  // only the model asked for, no temp file left behind
  EXPECT_EQ(files[0].extension(), ".bin");

  // The file alone reproduces the model.
  const std::optional<Model> direct = readCachedModel(files[0]);
  ASSERT_TRUE(direct.has_value());
  expectSameModel(*fresh, *direct);

  // A new catalog reads it back instead of parsing: make the file recognisable by editing a
  // vertex through the writer, then check the catalog returns the edited one.
  Model edited = *direct;
  edited.positions[0].x += 1.0f;
  ASSERT_TRUE(writeCachedModel(files[0], edited));
  {
    const Catalog catalog = openWithCache(cache.path());
    const auto warm = catalog.model(id);
    ASSERT_NE(warm, nullptr);
    expectSameModel(edited, *warm);
  }

  // A truncated cache file is not trusted: the model is parsed again and the file rewritten.
  const auto size = fs::file_size(files[0]);
  fs::resize_file(files[0], size / 2);
  EXPECT_FALSE(readCachedModel(files[0]).has_value());
  {
    const Catalog catalog = openWithCache(cache.path());
    const auto rebuilt = catalog.model(id);
    ASSERT_NE(rebuilt, nullptr);
    expectSameModel(*fresh, *rebuilt);
  }
  EXPECT_EQ(fs::file_size(files[0]), size);

  // A flipped payload byte fails the checksum.
  {
    std::fstream f(files[0], std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(static_cast<std::streamoff>(size - 7));
    f.put('\x5a');
  }
  EXPECT_FALSE(readCachedModel(files[0]).has_value());
  // Garbage is not a model either.
  {
    std::ofstream f(files[0], std::ios::binary | std::ios::trunc);
    f << "not a model";
  }
  EXPECT_FALSE(readCachedModel(files[0]).has_value());
}

TEST(Catalog, ConcurrentLoadsShareOneModel) {
  TempDir cache;
  const Catalog catalog = openWithCache(cache.path());
  constexpr int kThreads = 4;
  std::vector<std::shared_ptr<const Model>> got(kThreads);
  std::vector<std::thread> threads;
  for (int t = 0; t < kThreads; ++t) {
    threads.emplace_back(
        [&, t] { got[t] = catalog.model(t % 2 == 0 ? "Scopia#chair" : "eTeks#bookcase"); });
  }
  for (auto& t : threads) t.join();
  ASSERT_NE(got[0], nullptr);
  ASSERT_NE(got[1], nullptr);
  EXPECT_EQ(got[0], got[2]);
  EXPECT_EQ(got[1], got[3]);
  EXPECT_NE(got[0], got[1]);
}

}  // namespace
}  // namespace cow

namespace cow {
namespace {

// Cold (parse + write cache) against warm (read cache) loads of 50 models spread over the
// catalogs. A measurement, not a check: run with --gtest_also_run_disabled_tests.

// Every model of every catalog parses and fits its item's box (flat axes excepted): about
// 10 M triangles, parsed without writing a cache (a cache folder under /dev/null cannot be
// created).
TEST(Catalog, AllModelsLoadAndFit) {
  const Catalog catalog = openWithCache("/dev/null/no-model-cache");
  size_t triangles = 0;
  for (const CatalogItem& item : catalog.items()) {
    const auto model = catalog.model(item.id);
    if (item.model.ends_with("/lightSource.obj")) {  // invisible lights: lines, no faces
      EXPECT_EQ(model, nullptr);
      continue;
    }
    ASSERT_NE(model, nullptr) << item.id;
    triangles += model->triangles.size();
    const Vec3f size = bounds(*model).size();
    const Vec3f want{item.width_cm / 100, item.height_cm / 100, item.depth_cm / 100};
    for (const auto& [have, need] :
         {std::pair{size.x, want.x}, {size.y, want.y}, {size.z, want.z}}) {
      if (have > 0) {
        EXPECT_NEAR(have, need, 1e-3f) << item.id;
      }
    }
  }
  std::printf("%zu items, %zu triangles\n", catalog.items().size(), triangles);
}

}  // namespace
}  // namespace cow
