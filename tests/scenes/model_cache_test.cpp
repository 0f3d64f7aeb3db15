// Tests of the binary model cache on a hand-made model.
#include "scenes/model_cache.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <fstream>
#include <vector>

namespace cow {
namespace {

namespace fs = std::filesystem;

Model smallModel() {
  Model m;
  m.item_id = "test#quad";
  m.positions = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}};
  m.uvs = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};
  m.triangles = {{0, 1, 2}, {0, 2, 3}};
  m.triangle_material = {0, 1};
  m.triangle_group = {0, 0};
  m.group_names = {"quad \xc3\xa9"};
  Material a;
  a.name = "textured";
  a.texture = 0;
  Material b;
  b.name = "plain";
  b.diffuse = {0.25f, 0.5f, 0.75f};
  b.opacity = 0.5f;
  m.materials = {a, b};
  Texture t;
  t.name = "tex.png";
  t.width = 2;
  t.height = 1;
  t.rgb = {1, 2, 3, 4, 5, 6};
  m.textures = {t};
  return m;
}

class ModelCacheTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("cow-model-cache-test-" + std::to_string(::getpid()));
    fs::remove_all(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
};

TEST_F(ModelCacheTest, RoundTrip) {
  const fs::path path = dir_ / "sub" / "quad.bin";  // folders are created
  const Model m = smallModel();
  ASSERT_TRUE(writeCachedModel(path, m));
  const auto back = readCachedModel(path);
  ASSERT_TRUE(back.has_value());
  EXPECT_EQ(back->item_id, m.item_id);
  ASSERT_EQ(back->positions.size(), 4u);
  EXPECT_EQ(back->positions[2].x, 1.0f);
  EXPECT_EQ(back->positions[2].y, 1.0f);
  EXPECT_EQ(back->uvs[3].y, 1.0f);
  EXPECT_EQ(back->triangles, m.triangles);
  EXPECT_EQ(back->triangle_material, m.triangle_material);
  EXPECT_EQ(back->triangle_group, m.triangle_group);
  EXPECT_EQ(back->group_names, m.group_names);
  ASSERT_EQ(back->materials.size(), 2u);
  EXPECT_EQ(back->materials[0].texture, 0);
  EXPECT_EQ(back->materials[1].name, "plain");
  EXPECT_EQ(back->materials[1].diffuse.z, 0.75f);
  EXPECT_EQ(back->materials[1].opacity, 0.5f);
  ASSERT_EQ(back->textures.size(), 1u);
  EXPECT_EQ(back->textures[0].rgb, m.textures[0].rgb);
  // Only the file itself is left in the folder: the temporary was renamed.
  int files = 0;
  for (const auto& e : fs::directory_iterator(path.parent_path())) files += e.is_regular_file();
  EXPECT_EQ(files, 1);
}

TEST_F(ModelCacheTest, EveryTruncationIsRejected) {
  const fs::path path = dir_ / "quad.bin";
  ASSERT_TRUE(writeCachedModel(path, smallModel()));
  std::ifstream in(path, std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const fs::path cut = dir_ / "cut.bin";
  // Cuts inside the header, at its end, and spread over the payload down to one byte short.
  std::vector<size_t> lengths = {0, 1, 8, 55, 56, 57, bytes.size() - 1};
  for (size_t k = 1; k < 16; ++k) lengths.push_back(56 + (bytes.size() - 56) * k / 16);
  for (const size_t n : lengths) {
    std::ofstream(cut, std::ios::binary | std::ios::trunc)
        .write(bytes.data(), static_cast<std::streamsize>(n));
    ASSERT_FALSE(readCachedModel(cut).has_value()) << n;
  }
  // Trailing bytes are damage too.
  std::ofstream(cut, std::ios::binary | std::ios::trunc) << bytes << "x";
  EXPECT_FALSE(readCachedModel(cut).has_value());
  EXPECT_FALSE(readCachedModel(dir_ / "absent.bin").has_value());
}

TEST_F(ModelCacheTest, BadIndicesAreRejectedEvenWithAGoodChecksum) {
  Model m = smallModel();
  m.triangles[1][2] = 4;  // one past the last vertex
  ASSERT_TRUE(writeCachedModel(dir_ / "a.bin", m));
  EXPECT_FALSE(readCachedModel(dir_ / "a.bin").has_value());
  m = smallModel();
  m.triangle_material[0] = 2;
  ASSERT_TRUE(writeCachedModel(dir_ / "b.bin", m));
  EXPECT_FALSE(readCachedModel(dir_ / "b.bin").has_value());
  m = smallModel();
  m.materials[1].texture = 1;
  ASSERT_TRUE(writeCachedModel(dir_ / "c.bin", m));
  EXPECT_FALSE(readCachedModel(dir_ / "c.bin").has_value());
}

TEST_F(ModelCacheTest, FlippedByteFailsTheChecksum) {
  const fs::path path = dir_ / "quad.bin";
  ASSERT_TRUE(writeCachedModel(path, smallModel()));
  const auto size = fs::file_size(path);
  for (const std::streamoff at : {std::streamoff(60), static_cast<std::streamoff>(size - 1)}) {
    ASSERT_TRUE(writeCachedModel(path, smallModel()));
    std::fstream f(path, std::ios::in | std::ios::out | std::ios::binary);
    f.seekg(at);
    const char c = static_cast<char>(f.get());
    f.seekp(at);
    f.put(static_cast<char>(c ^ 0x10));
    f.close();
    EXPECT_FALSE(readCachedModel(path).has_value()) << at;
  }
}

}  // namespace
}  // namespace cow
