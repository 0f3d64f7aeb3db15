// Tests of the zip reader on hand-made archives.
#include "scenes/zip_archive.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <fstream>

#include "engine/error.hpp"
#include "tests/scenes/zip_fixture.hpp"

namespace cow {
namespace {

namespace fs = std::filesystem;

// A file name under the temp dir, removed when the test ends, even after a failure.
class TempFile {
 public:
  explicit TempFile(const std::string& name)
      : path_(fs::temp_directory_path() /
              ("cow-zip-test-" + std::to_string(::getpid()) + "-" + name)) {}
  ~TempFile() {
    std::error_code ec;
    fs::remove(path_, ec);
  }
  const fs::path& path() const { return path_; }

 private:
  fs::path path_;
};

TEST(ZipArchive, ReadsMembersByName) {
  const TempFile file("ok.zip");
  const fs::path& path = file.path();
  testing::writeStoredZip(path, {{"a.txt", "hello"}, {"dir/B.obj", "v 1 2 3\n"}, {"empty", ""}});
  {
    const ZipArchive zip(path);
    EXPECT_EQ(zip.names(), (std::vector<std::string>{"a.txt", "dir/B.obj", "empty"}));
    EXPECT_TRUE(zip.contains("dir/B.obj"));
    EXPECT_FALSE(zip.contains("dir/b.obj"));
    EXPECT_EQ(zip.read("a.txt").value(), "hello");
    EXPECT_EQ(zip.read("empty").value(), "");
    EXPECT_FALSE(zip.read("missing").has_value());
    EXPECT_FALSE(zip.read("dir/b.obj").has_value());
    EXPECT_EQ(zip.read("dir/b.obj", true).value(), "v 1 2 3\n");
  }
}

TEST(ZipArchive, MissingFileIsAnError) {
  try {
    const ZipArchive zip("/nonexistent/cow/none.sh3f");
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_EQ(e.where(), "/nonexistent/cow/none.sh3f");
  }
}

TEST(ZipArchive, NotAZipIsAnError) {
  const TempFile file("text.zip");
  const fs::path& path = file.path();
  std::ofstream(path) << "this is not a zip archive, just some text that is long enough";
  EXPECT_THROW(ZipArchive zip(path), Error);
}

TEST(ZipArchive, TruncatedIsAnErrorNamingTheFile) {
  const TempFile file("cut.zip");
  const fs::path& path = file.path();
  testing::writeStoredZip(path, {{"a.txt", std::string(1000, 'a')}, {"b.txt", "bbb"}});
  fs::resize_file(path, fs::file_size(path) - 30);
  try {
    const ZipArchive zip(path);
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_EQ(e.where(), path.string());
  }
}

TEST(ZipArchive, DamagedMemberIsAnErrorNamingFileAndMember) {
  const TempFile file("crc.zip");
  const fs::path& path = file.path();
  const auto offsets = testing::writeStoredZip(path, {{"good.txt", "fine"}, {"bad.txt", "xxxx"}});
  {
    std::fstream f(path, std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(static_cast<std::streamoff>(offsets[1]));
    f.put('y');  // the CRC no longer matches
  }
  const ZipArchive zip(path);
  EXPECT_EQ(zip.read("good.txt").value(), "fine");
  try {
    zip.read("bad.txt");
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_EQ(e.where(), path.string());
    EXPECT_NE(std::string(e.what()).find("bad.txt"), std::string::npos);
  }
}

}  // namespace
}  // namespace cow
