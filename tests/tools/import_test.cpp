// cow scenes import and cow scenes gen --preset sh3d-examples end to end: a Sweet Home 3D home
// (a .sh3d zip and its bare Home.xml) becomes a house that stats, renders, samples episodes and
// evaluates like a generated one; bad homes are one line naming the file and the element, exit
// code 2, with nothing written.
#include <zip.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <string>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "scenes/house.hpp"
#include "tests/scenes/sh3d_examples.hpp"
#include "tests/tools/cli_runner.hpp"

namespace {

namespace fs = std::filesystem;
using cow::testing::exampleXml;
using cow::testing::readFile;
using cow::testing::Result;

void writeText(const fs::path& path, const std::string& text) {
  std::ofstream(path, std::ios::binary) << text;
}

// A .sh3d as Sweet Home 3D writes it: a zip whose Home.xml member is the home.
void writeSh3d(const fs::path& path, const std::string& xml) {
  int error = 0;
  zip_t* z = zip_open(path.c_str(), ZIP_CREATE | ZIP_TRUNCATE, &error);
  ASSERT_NE(z, nullptr);
  zip_source_t* source = zip_source_buffer(z, xml.data(), xml.size(), 0);
  ASSERT_GE(zip_file_add(z, "Home.xml", source, ZIP_FL_OVERWRITE), 0);
  ASSERT_EQ(zip_close(z), 0);
}

class ImportTest : public cow::testing::CliTest {};

TEST_F(ImportTest, ASweetHome3DHomeIsAHouseLikeAnyOther) {
  const fs::path home = dir_ / "Studio.sh3d";
  ASSERT_NO_FATAL_FAILURE(writeSh3d(home, exampleXml("Studio")));
  const fs::path houses = dir_ / "houses";
  const Result imported = cow("scenes import " + home.string() + " --out " + houses.string());
  ASSERT_EQ(imported.exit_code, 0) << imported.err;
  EXPECT_NE(imported.out.find("5 rooms, 16 walls"), std::string::npos) << imported.out;
  EXPECT_NE(imported.out.find("1 doorway and 3 windows cut"), std::string::npos) << imported.out;
  const fs::path house = houses / "Studio.json";
  ASSERT_TRUE(fs::exists(house));
  EXPECT_EQ(cow::readHouse(house).source, "Studio.sh3d");
  // The bare Home.xml gives the same house but for where it came from.
  const fs::path xml = dir_ / "Studio.xml";
  writeText(xml, exampleXml("Studio"));
  ASSERT_EQ(cow("scenes import " + xml.string() + " --out " + (dir_ / "again").string()).exit_code,
            0);
  cow::HouseSpec a = cow::readHouse(house), b = cow::readHouse(dir_ / "again" / "Studio.json");
  b.source = a.source;
  EXPECT_EQ(a, b);

  const Result stats = cow("scenes stats " + houses.string());
  ASSERT_EQ(stats.exit_code, 0) << stats.err;
  EXPECT_NE(stats.out.find("Studio.json"), std::string::npos) << stats.out;

  const fs::path prefix = dir_ / "view";
  const Result render =
      cow("render " + house.string() + " --width 160 --height 120 --out " + prefix.string());
  ASSERT_EQ(render.exit_code, 0) << render.err;
  const cv::Mat rgb = cv::imread(prefix.string() + "_rgb.png", cv::IMREAD_COLOR);
  ASSERT_FALSE(rgb.empty());
  double lo = 0, hi = 0;
  cv::minMaxLoc(rgb.reshape(1), &lo, &hi);
  EXPECT_GT(hi - lo, 50);

  // Episodes are sampled and run as usual: oracle CoW finds things in a studio.
  const fs::path episodes = dir_ / "episodes.json.gz";
  const Result gen = cow("episodes gen --preset habitat-like --split val --houses " +
                         houses.string() + " --per-house 4 --out " + episodes.string());
  ASSERT_EQ(gen.exit_code, 0) << gen.err;
  const Result eval = cow("eval --preset habitat-like --episodes " + episodes.string() +
                          " --houses " + houses.string() + " --out " + (dir_ / "run").string());
  ASSERT_EQ(eval.exit_code, 0) << eval.err;
  const std::vector<std::string> lines =
      cow::testing::sortedResultLines(dir_ / "run" / "episodes.jsonl");
  ASSERT_EQ(lines.size(), 4u);
  int successes = 0;
  for (const std::string& line : lines)
    successes += line.find("\"success_habitat\":true") != std::string::npos;
  EXPECT_GE(successes, 2) << eval.out;
}

// A piece the catalogue lacks is named in a warning and left out; the import goes on.
TEST_F(ImportTest, UnknownPiecesAreAWarningNotAnError) {
  const fs::path home = dir_ / "Odd.xml";
  writeText(home, cow::testing::studioWithAnUnknownChair());
  const Result r = cow("scenes import " + home.string() + " --out " + (dir_ / "odd").string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("warning: " + home.string() +
                       ": 1 piece not in the catalogue, left out: Chair (nowhere#stool)"),
            std::string::npos)
      << r.err;
  EXPECT_NE(r.out.find("1 unknown piece"), std::string::npos) << r.out;
  EXPECT_TRUE(fs::exists(dir_ / "odd" / "Odd.json"));
}

TEST_F(ImportTest, TheExampleHomesAreAPreset) {
  const fs::path houses = dir_ / "examples";
  const Result gen = cow("scenes gen --preset sh3d-examples --out " + houses.string());
  ASSERT_EQ(gen.exit_code, 0) << gen.err;
  EXPECT_NE(gen.out.find("11 houses from 9 example homes"), std::string::npos) << gen.out;
  size_t files = 0;
  for (const auto& entry : fs::directory_iterator(houses)) {
    const cow::HouseSpec spec = cow::readHouse(entry.path());
    EXPECT_EQ(spec.preset, "sh3d-examples");
    EXPECT_EQ(spec.split, "val");
    EXPECT_FALSE(spec.source.empty());
    ++files;
  }
  EXPECT_EQ(files, 11u);
  EXPECT_TRUE(fs::exists(houses / "2BedroomHouseWithBasement_1.json"));
  EXPECT_TRUE(fs::exists(houses / "1BedroomApartmentWithRoundWall.json"));
}

// Each bad home: one line naming the file (and the element), exit code 2, no folder written.
TEST_F(ImportTest, BadHomesAreOneClearLine) {
  std::string zero = exampleXml("Studio");
  const size_t wall = zero.find("xEnd='410.5' yEnd='-3.0'");
  ASSERT_NE(wall, std::string::npos);
  zero.replace(wall, 24, "xEnd='2.8' yEnd='-2.9999847'");
  // A joint needs both neighbours: this wall keeps only its start's.
  const size_t at_end = zero.rfind(" wallAtEnd='wall1'", wall);
  ASSERT_NE(at_end, std::string::npos);
  zero.erase(at_end, 18);
  std::string nan_size = exampleXml("Studio");
  const size_t width = nan_size.find(" width='", nan_size.find("<pieceOfFurniture "));
  nan_size.replace(width, 8, " width='NaN' old='");

  const std::string good = exampleXml("Studio");
  const fs::path truncated = dir_ / "truncated.sh3d";
  ASSERT_NO_FATAL_FAILURE(writeSh3d(truncated, good));
  fs::resize_file(truncated, fs::file_size(truncated) / 2);
  const fs::path no_home = dir_ / "nohome.sh3d";
  ASSERT_NO_FATAL_FAILURE(writeSh3d(no_home, good));
  {  // the same zip with its member renamed
    int error = 0;
    zip_t* z = zip_open(no_home.c_str(), 0, &error);
    ASSERT_NE(z, nullptr);
    ASSERT_EQ(zip_file_rename(z, 0, "Other.xml", 0), 0);
    ASSERT_EQ(zip_close(z), 0);
  }
  const fs::path not_home = dir_ / "house.xml", zero_wall = dir_ / "zero.xml",
                 nan_piece = dir_ / "nan.xml";
  writeText(not_home, "<?xml version='1.0'?><house><wall/></house>");
  writeText(zero_wall, zero);
  writeText(nan_piece, nan_size);
  const struct {
    fs::path file;
    std::string message;
  } cases[] = {
      {truncated, truncated.string() + ": "},
      {no_home, no_home.string() + ": "},
      {not_home, not_home.string() + ": "},
      {zero_wall, zero_wall.string() + ": wall 'wall0': zero length"},
      {nan_piece, nan_piece.string() + ": pieceOfFurniture"},
      {dir_ / "missing.sh3d", (dir_ / "missing.sh3d").string() + ": "},
  };
  for (const auto& c : cases) {
    const fs::path out = dir_ / ("out_" + c.file.stem().string());
    const Result r = cow("scenes import " + c.file.string() + " --out " + out.string());
    EXPECT_EQ(r.exit_code, 2) << c.file;
    EXPECT_EQ(r.err.rfind("cow: " + c.message, 0), 0u) << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
    EXPECT_FALSE(fs::exists(out)) << c.file;
  }
  // The NaN size is named as such.
  const Result nan = cow("scenes import " + nan_piece.string() + " --out " + (dir_ / "o").string());
  EXPECT_NE(nan.err.find("width 'NaN' is not a finite number"), std::string::npos) << nan.err;
  // A good home before a bad one: nothing of either is written.
  writeText(dir_ / "Studio.xml", good);
  const Result mixed = cow("scenes import " + (dir_ / "Studio.xml").string() + " " +
                           not_home.string() + " --out " + (dir_ / "mixed").string());
  EXPECT_EQ(mixed.exit_code, 2);
  EXPECT_FALSE(fs::exists(dir_ / "mixed"));
}

}  // namespace
