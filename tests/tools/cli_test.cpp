// The `cow` command end to end: the built binary run as a user runs it, checking exit codes, the
// one-line errors for bad input, and the files it writes.
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "tests/tools/cli_runner.hpp"

namespace {

namespace fs = std::filesystem;
using cow::testing::CliTest;
using cow::testing::readFile;
using cow::testing::Result;

TEST_F(CliTest, HelpListsEveryCommand) {
  const Result r = cow("--help");
  EXPECT_EQ(r.exit_code, 0);
  for (const char* name : {"scenes", "render", "episodes", "eval"})
    EXPECT_NE(r.out.find(name), std::string::npos);
  for (const char* sub :
       {"scenes --help", "scenes gen --help", "scenes stats --help", "render --help",
        "episodes gen --help", "episodes stats --help", "eval --help"}) {
    const Result h = cow(sub);
    EXPECT_EQ(h.exit_code, 0) << sub;
    EXPECT_NE(h.out.find("--"), std::string::npos) << sub;
  }
}

TEST_F(CliTest, UnknownOptionIsUsageErrorWithExitCode2) {
  const Result r = cow("scenes gen --no-such-option");
  EXPECT_EQ(r.exit_code, 2);
}

TEST_F(CliTest, MissingHouseFileNamesIt) {
  const fs::path missing = dir_ / "no_such_house.json";
  const Result r =
      cow("render " + missing.string() + " --pose 1,1,0 --out " + (dir_ / "x").string());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find(missing.string()), std::string::npos) << r.err;
  EXPECT_EQ(lineCount(r.err), 1) << r.err;
}

TEST_F(CliTest, MalformedHouseJsonNamesFile) {
  const fs::path bad = dir_ / "broken.json";
  std::ofstream(bad) << "{\"version\": 1, \"rooms\": [ {\"type\": ";
  const Result r = cow("render " + bad.string() + " --pose 1,1,0 --out " + (dir_ / "x").string());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find(bad.string()), std::string::npos) << r.err;
  EXPECT_EQ(lineCount(r.err), 1) << r.err;
}

TEST_F(CliTest, HouseWithMissingFieldNamesField) {
  const fs::path bad = dir_ / "no_rooms.json";
  std::ofstream(bad) << "{\"version\": 1, \"preset\": \"habitat-like\"}";
  const Result r = cow("render " + bad.string() + " --pose 1,1,0 --out " + (dir_ / "x").string());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find(bad.string()), std::string::npos) << r.err;
  EXPECT_EQ(lineCount(r.err), 1) << r.err;
}

TEST_F(CliTest, MissingFurniturePackageNamesTheFolder) {
  const fs::path none = dir_ / "no_furniture_here";
  const Result r = cow("scenes gen --count 1 --out " + (dir_ / "houses").string(),
                       "COW_FURNITURE_DIR=" + none.string());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find(none.string()), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("setup"), std::string::npos) << r.err;
  EXPECT_EQ(lineCount(r.err), 1) << r.err;
}

TEST_F(CliTest, TruncatedCatalogZipNamesTheFile) {
  const fs::path src = "/usr/share/sweethome3d/furniture/KatorLegaz.sh3f";
  ASSERT_TRUE(fs::exists(src)) << "sweethome3d-furniture is not installed";
  const fs::path furniture = dir_ / "furniture";
  fs::create_directories(furniture);
  const std::string bytes = readFile(src);
  std::ofstream(furniture / "KatorLegaz.sh3f", std::ios::binary)
      .write(bytes.data(), static_cast<std::streamsize>(bytes.size() / 3));
  const Result r = cow("scenes gen --count 1 --out " + (dir_ / "houses").string() +
                       " --furniture-dir " + furniture.string());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("KatorLegaz.sh3f"), std::string::npos) << r.err;
  EXPECT_EQ(lineCount(r.err), 1) << r.err;
}

TEST_F(CliTest, BadPoseIsClearError) {
  const Result gen = cow("scenes gen --preset robothor-like --split val --count 1 --out " +
                         (dir_ / "houses").string());
  ASSERT_EQ(gen.exit_code, 0) << gen.err;
  const fs::path house = dir_ / "houses" / "robothor-like_val_0000.json";
  const Result r =
      cow("render " + house.string() + " --pose 1,two,0 --out " + (dir_ / "x").string());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--pose"), std::string::npos) << r.err;
  // Poses no ray can start from, once aborts inside the ray tracer: one line, exit 2, no image.
  for (const std::string pose : {"nan,nan,nan", "1e30,1e30,0", "2,1,inf", "500,0,0"}) {
    const Result bad =
        cow("render " + house.string() + " --pose " + pose + " --out " + (dir_ / "y").string());
    EXPECT_EQ(bad.exit_code, 2) << pose << ": " << bad.err;
    EXPECT_EQ(lineCount(bad.err), 1) << bad.err;
    EXPECT_NE(bad.err.find("--pose: "), std::string::npos) << bad.err;
    EXPECT_FALSE(fs::exists(dir_ / "y_rgb.png")) << pose;
  }
}

// An --out that cannot be written is refused before any work, in one line, by every command
// that writes files (once scenes gen and render raised the raw filesystem error, exit 1).
TEST_F(CliTest, UnwritableOutIsOneClearLine) {
  const fs::path file = dir_ / "a_file";
  std::ofstream(file) << "x";
  const fs::path house = dir_ / "house.json";
  std::ofstream(house) << "{}";  // never read: the --out check comes first
  const std::string under = (file / "x").string();
  const std::pair<std::string, std::string> commands[] = {
      {"scenes gen --count 1 --out " + file.string(), file.string() + ": is a file, not a folder"},
      {"render " + house.string() + " --out " + under, file.string() + ": is a file, not a folder"},
      {"render-map " + house.string() + " --out " + under + ".png",
       file.string() + ": is a file, not a folder"},
      {"episodes gen --houses " + dir_.string() + " --out " + under + ".json",
       file.string() + ": is a file, not a folder"},
      {"episodes gen --houses " + dir_.string() + " --out " + dir_.string(),
       dir_.string() + ": is a folder, not a file"},
  };
  for (const auto& [command, message] : commands) {
    const Result r = cow(command);
    EXPECT_EQ(r.exit_code, 2) << command << "\n" << r.err;
    EXPECT_NE(r.err.find("--out " + message), std::string::npos) << command << "\n" << r.err;
    EXPECT_EQ(lineCount(r.err), 1) << r.err;
  }
}

TEST_F(CliTest, GenerateStatsAndRender) {
  const fs::path houses = dir_ / "houses";
  const Result gen =
      cow("scenes gen --preset robothor-like --split val --count 2 --out " + houses.string());
  ASSERT_EQ(gen.exit_code, 0) << gen.err;
  const fs::path house = houses / "robothor-like_val_0000.json";
  ASSERT_TRUE(fs::exists(house));
  ASSERT_TRUE(fs::exists(houses / "robothor-like_val_0001.json"));

  // Generation is deterministic: the same house again is byte-identical.
  const fs::path again = dir_ / "again";
  ASSERT_EQ(cow("scenes gen --preset robothor-like --split val --count 1 --out " + again.string())
                .exit_code,
            0);
  EXPECT_EQ(readFile(house), readFile(again / "robothor-like_val_0000.json"));

  const Result stats = cow("scenes stats " + houses.string());
  ASSERT_EQ(stats.exit_code, 0) << stats.err;
  EXPECT_NE(stats.out.find("robothor-like_val_0001.json"), std::string::npos) << stats.out;
  EXPECT_NE(stats.out.find("triangles"), std::string::npos);
  EXPECT_NE(stats.out.find("houses with a room not reachable on the navmesh: 0"), std::string::npos)
      << stats.out;

  const fs::path prefix = dir_ / "view" / "house0";
  const Result render =
      cow("render " + house.string() + " --width 160 --height 120 --out " + prefix.string());
  ASSERT_EQ(render.exit_code, 0) << render.err;
  for (const char* suffix : {"_rgb.png", "_depth.png", "_instance.png"}) {
    const cv::Mat image = cv::imread(prefix.string() + suffix, cv::IMREAD_COLOR);
    ASSERT_FALSE(image.empty()) << suffix;
    EXPECT_EQ(image.cols, 160) << suffix;
    EXPECT_EQ(image.rows, 120) << suffix;
    // Not a blank picture: a furnished room has many colours.
    double lo = 0, hi = 0;
    cv::minMaxLoc(image.reshape(1), &lo, &hi);
    EXPECT_GT(hi - lo, 50) << suffix;
  }
  // The chosen pose faces furniture: the legend (id, pixel share, category, name) lists
  // instances other than walls, floor and ceiling.
  std::istringstream legend(render.out);
  std::string line;
  int furniture = 0;
  while (std::getline(legend, line)) {
    std::istringstream fields(line);
    int id = 0;
    std::string share, category;
    if (fields >> id >> share >> category && share.back() == '%' && category != "wall" &&
        category != "floor" && category != "ceiling")
      ++furniture;
  }
  EXPECT_GE(furniture, 2) << render.out;
}

}  // namespace
