#include "io/trajectory.hpp"

#include <gtest/gtest.h>

#include <string>

#include "engine/error.hpp"
#include "io/sweep.hpp"

namespace cow {
namespace {

EpisodeTrajectory sample() {
  EpisodeTrajectory t;
  t.episode_id = "ep 7";
  t.index = 7;
  t.odometry = "slam";
  t.ate = 0.125f;
  t.truth = {{1.0f, 2.0f}, {1.25f, 2.0f}};
  t.estimated = {{1.0f, 2.0f}, {1.2501f, 1.9999f}};
  t.dead_reckoned = {{1.0f, 2.0f}, {1.3f, 2.05f}};
  return t;
}

TEST(Trajectory, JsonRoundTripToATenthOfAMillimetre) {
  EpisodeTrajectory t = sample();
  t.estimated[1] = {1.25004f, -3.00006f};  // rounded to 0.1 mm
  const EpisodeTrajectory back = parseTrajectory(trajectoryJson(t), "t.json");
  EXPECT_EQ(back.episode_id, "ep 7");
  EXPECT_EQ(back.index, 7);
  EXPECT_EQ(back.odometry, "slam");
  EXPECT_EQ(back.ate, 0.125f);
  ASSERT_EQ(back.estimated.size(), 2u);
  EXPECT_FLOAT_EQ(back.estimated[1].x, 1.25f);
  EXPECT_FLOAT_EQ(back.estimated[1].y, -3.0001f);
  EXPECT_FLOAT_EQ(back.dead_reckoned[1].y, 2.05f);
  EXPECT_EQ(trajectoryPath("d", 7), std::filesystem::path("d/episode_7.json"));
  EXPECT_EQ(trajectoryMapPath("d", 7), std::filesystem::path("d/episode_7_map.png"));
}

TEST(Trajectory, MalformedFilesNameWhatIsWrong) {
  const auto message = [](const std::string& text) {
    try {
      parseTrajectory(text, "t.json");
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EpisodeTrajectory t = sample();
  t.dead_reckoned.pop_back();
  EXPECT_NE(message(trajectoryJson(t)).find("differ in length"), std::string::npos);
  std::string text = trajectoryJson(sample());
  text.replace(text.find("[1.25,2.0]"), 10, "[1.25]");  // the first: true[1]
  EXPECT_NE(message(text).find("true[1]: expected [x, z]"), std::string::npos) << message(text);
  EXPECT_NE(message("{}").find("t.json"), std::string::npos);
}

TEST(Sweep, AxesMultiplyInOrderAndRepeatedKeysAddValues) {
  const std::vector<SweepAxis> axes =
      parseSweepAxes({"odometry=dead-reckoning,slam", "actuation_noise_scale=1",
                      "actuation_noise_scale=2", "explorer=learned:a/b.safetensors"});
  ASSERT_EQ(axes.size(), 3u);
  EXPECT_EQ(axes[1].values, (std::vector<std::string>{"1", "2"}));
  const std::vector<SweepPoint> points = sweepPoints(axes);
  ASSERT_EQ(points.size(), 4u);
  EXPECT_EQ(points[0].name,
            "odometry=dead-reckoning,actuation_noise_scale=1,explorer=learned:a_b.safetensors");
  EXPECT_EQ(points[1].name,
            "odometry=dead-reckoning,actuation_noise_scale=2,explorer=learned:a_b.safetensors");
  EXPECT_EQ(points[3].assignments,
            (std::vector<std::string>{"odometry=slam", "actuation_noise_scale=2",
                                      "explorer=learned:a/b.safetensors"}));
  EXPECT_THROW(parseSweepAxes({"odometry"}), Error);
  EXPECT_THROW(parseSweepAxes({"odometry=slam,"}), Error);
  EXPECT_THROW(parseSweepAxes({"odometry=slam", "odometry=slam"}), Error);
}

TEST(Sweep, MarkdownRowPerCombination) {
  std::vector<SweepPoint> points = sweepPoints(parseSweepAxes({"odometry=slam,true-pose"}));
  std::vector<Summary> summaries(2);
  summaries[0].overall.episodes = 3;
  summaries[0].overall.success = 2.0 / 3.0;
  summaries[0].overall.spl = 0.5;
  summaries[0].overall.ate = 0.0125;
  summaries[1].interrupted = true;
  const std::string md = sweepMarkdown(points, summaries);
  EXPECT_NE(md.find("| odometry=slam | 3 | 66.7 | 50.0 | 0.0 | 0.013 | 0.0 | 0.0 |\n"),
            std::string::npos)
      << md;
  EXPECT_NE(md.find("| odometry=true-pose | 0 |"), std::string::npos);
  EXPECT_NE(md.find("(interrupted)"), std::string::npos);
}

}  // namespace
}  // namespace cow
