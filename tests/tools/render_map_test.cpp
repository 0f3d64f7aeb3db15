// cow render-map end to end: the map's size follows the house and --scale, the navmesh, goal
// objects and the shortest path are where the house and the episode put them, and bad input is
// one line with exit code 2.
#include <cstdio>
#include <filesystem>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "tests/tools/cli_runner.hpp"

namespace {

namespace fs = std::filesystem;
using cow::testing::Result;

const cv::Vec3b kPath{0, 130, 255};  // BGR, the path colour of render_map_command.cpp

struct Goal {
  cv::Point centre;
  cv::Vec3b colour;  // BGR
};

struct Printed {
  int map_width = 0, map_height = 0;
  cv::Point start{-1, -1};
  std::vector<Goal> goals;
};

// What the command prints: "wrote PNG (WxH, map WxH px ...", "episode ...: start pixel u,v" and
// "goal ID CATEGORY centre pixel u,v colour #rrggbb".
Printed parse(const std::string& out) {
  Printed p;
  std::istringstream in(out);
  for (std::string line; std::getline(in, line);) {
    size_t at = line.find(", map ");
    if (line.rfind("wrote ", 0) == 0 && at != std::string::npos)
      std::sscanf(line.c_str() + at, ", map %dx%d", &p.map_width, &p.map_height);
    at = line.find("start pixel ");
    if (at != std::string::npos)
      std::sscanf(line.c_str() + at, "start pixel %d,%d", &p.start.x, &p.start.y);
    at = line.find("centre pixel ");
    if (line.rfind("goal ", 0) == 0 && at != std::string::npos) {
      Goal g;
      unsigned r = 0, gr = 0, b = 0;
      if (std::sscanf(line.c_str() + at, "centre pixel %d,%d colour #%02x%02x%02x", &g.centre.x,
                      &g.centre.y, &r, &gr, &b) == 5) {
        g.colour = cv::Vec3b(static_cast<uchar>(b), static_cast<uchar>(gr), static_cast<uchar>(r));
        p.goals.push_back(g);
      }
    }
  }
  return p;
}

class RenderMapTest : public cow::testing::CliTest {
 protected:
  void SetUp() override {
    CliTest::SetUp();
    const Result houses = cow("scenes gen --preset robothor-like --split val --count 1 --out " +
                              (dir_ / "houses").string());
    ASSERT_EQ(houses.exit_code, 0) << houses.err;
    const Result gen = cow("episodes gen --preset robothor-like --split val --houses " +
                           (dir_ / "houses").string() + " --per-house 3 --out " + dataset());
    ASSERT_EQ(gen.exit_code, 0) << gen.err;
  }
  std::string house() const { return (dir_ / "houses" / "robothor-like_val_0000.json").string(); }
  std::string dataset() const { return (dir_ / "episodes.json.gz").string(); }
  std::string png(const std::string& name) const { return (dir_ / name).string(); }
};

TEST_F(RenderMapTest, SizeFollowsTheHouseAndScale) {
  const Result small = cow("render-map " + house() + " --scale 40 --out " + png("s.png"));
  ASSERT_EQ(small.exit_code, 0) << small.err;
  const Result large = cow("render-map " + house() + " --scale 80 --out " + png("l.png"));
  ASSERT_EQ(large.exit_code, 0) << large.err;
  const Printed s = parse(small.out), l = parse(large.out);
  const cv::Mat a = cv::imread(png("s.png")), b = cv::imread(png("l.png"));
  ASSERT_FALSE(a.empty());
  ASSERT_FALSE(b.empty());
  EXPECT_EQ(a.cols, s.map_width);
  EXPECT_EQ(b.cols, l.map_width);
  // The legend strip goes below the map.
  EXPECT_GT(a.rows, s.map_height);
  EXPECT_GT(b.rows, l.map_height);
  // Twice the pixels per metre, twice the map (each side rounded up).
  EXPECT_NEAR(l.map_width, 2 * s.map_width, 2);
  EXPECT_NEAR(l.map_height, 2 * s.map_height, 2);
  // A robothor-like apartment is several metres across (plus 0.5 m margins).
  EXPECT_GT(s.map_width, 40 * 4);
  EXPECT_GT(s.map_height, 40 * 4);
}

TEST_F(RenderMapTest, DrawsNavmeshGoalsAndPath) {
  const Result with = cow("render-map " + house() + " --scale 80 --out " + png("e.png") +
                          " --episodes " + dataset() + " --episode 0");
  ASSERT_EQ(with.exit_code, 0) << with.err;
  const Result without = cow("render-map " + house() + " --scale 80 --out " + png("n.png"));
  ASSERT_EQ(without.exit_code, 0) << without.err;
  const Printed p = parse(with.out);
  const cv::Mat episode = cv::imread(png("e.png")), plain = cv::imread(png("n.png"));
  // Same map; the legend below it lists the episode's marks as well.
  ASSERT_EQ(episode.cols, plain.cols);
  ASSERT_GT(episode.rows, p.map_height);
  ASSERT_GT(plain.rows, p.map_height);
  ASSERT_GE(p.start.x, 0) << with.out;
  ASSERT_FALSE(p.goals.empty()) << with.out;

  // The start is navigable: on the plain map its neighbourhood carries the blue overlay.
  int blue = 0;
  for (int dy = -2; dy <= 2; ++dy)
    for (int dx = -2; dx <= 2; ++dx) {
      const cv::Vec3b c = plain.at<cv::Vec3b>(p.start + cv::Point(dx, dy));
      blue += c[0] > c[2] + 20;
    }
  EXPECT_GE(blue, 20) << "start " << p.start;

  // Goal objects are filled with their category's colour (a room label may hide a few).
  int coloured = 0;
  for (const Goal& g : p.goals) coloured += episode.at<cv::Vec3b>(g.centre) == g.colour;
  EXPECT_GE(2 * coloured, static_cast<int>(p.goals.size())) << with.out;

  // The path is drawn between the start and the goals, and only on the episode's map.
  cv::Rect span(p.start, p.start + cv::Point(1, 1));
  for (const Goal& g : p.goals) span |= cv::Rect(g.centre, g.centre + cv::Point(1, 1));
  int path = 0, path_plain = 0, near_start = 0;
  for (int y = 0; y < p.map_height; ++y)
    for (int x = 0; x < episode.cols; ++x) {
      const bool on = episode.at<cv::Vec3b>(y, x) == kPath;
      path += on && span.contains({x, y});
      near_start += on && std::abs(x - p.start.x) < 20 && std::abs(y - p.start.y) < 20;
      path_plain += plain.at<cv::Vec3b>(y, x) == kPath;
    }
  EXPECT_GT(path, 50);
  EXPECT_GT(near_start, 0);
  EXPECT_EQ(path_plain, 0);
}

TEST_F(RenderMapTest, BadInputIsOneLineWithExitCode2) {
  const std::string missing = (dir_ / "nowhere.json").string();
  Result r = cow("render-map " + missing + " --out " + png("x.png"));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find(missing), std::string::npos) << r.err;
  EXPECT_EQ(lineCount(r.err), 1) << r.err;

  r = cow("render-map " + house() + " --out " + png("x.png") + " --episodes " + dataset() +
          " --episode 12345");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--episode"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("12345"), std::string::npos) << r.err;
  EXPECT_EQ(lineCount(r.err), 1) << r.err;

  // The same house under another name has no episodes in the dataset.
  const fs::path other = dir_ / "other.json";
  fs::copy_file(house(), other);
  r = cow("render-map " + other.string() + " --out " + png("x.png") + " --episodes " + dataset() +
          " --episode 0");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find(dataset()), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("other"), std::string::npos) << r.err;
  EXPECT_EQ(lineCount(r.err), 1) << r.err;

  r = cow("render-map " + house() + " --out " + png("x.png") + " --episode 0");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--episodes"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(png("x.png")));
}

}  // namespace
