// cow eval --video / --video-ids: one MP4 per selected episode with one frame per step plus
// the held outcome frames, which decodes back (H.264 by default, MPEG-4 with --video-codec
// mpeg4); writing videos leaves the results byte for byte the same; a bad id list or codec is
// one line and exit code 2.
#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>

#include "tests/support/chromium_support.hpp"
#include "tests/support/video_support.hpp"
#include "tests/tools/cli_runner.hpp"

namespace {

namespace fs = std::filesystem;
using cow::testing::readFile;
using cow::testing::Result;

// io/video.hpp's VideoConfig defaults: 224-pixel panels (the 224 x 224 camera unscaled: three
// of them side by side), a 44-pixel caption, the outcome held for 10 frames.
constexpr int kFrameWidth = 3 * 224, kFrameHeight = 224 + 44, kOutcomeFrames = 10;

// One house, three episodes.
class VideoTest : public cow::testing::SmallDatasetTest {
 protected:
  VideoTest() : SmallDatasetTest(1, 3) {}

  Result eval(const std::string& run, const std::string& extra) {
    return cow("eval --preset robothor-like --episodes " + dataset().string() + " --out " +
               (dir_ / run).string() + " --max-steps 20 --batch 4 " + extra);
  }
  // The "steps" of episode `id` in a run's episodes.jsonl.
  int stepsOf(const std::string& run, int id) {
    std::istringstream in(readFile(dir_ / run / "episodes.jsonl"));
    for (std::string line; std::getline(in, line);) {
      if (line.find(",\"index\":" + std::to_string(id) + ",") == std::string::npos) continue;
      const size_t at = line.find("\"steps\":");
      return at == std::string::npos ? -1 : std::stoi(line.substr(at + 8));
    }
    return -1;
  }
};

TEST_F(VideoTest, OneFramePerStepThenTheOutcome) {
  const Result r = eval("run", "--video 2");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  for (int id = 0; id < 2; ++id) {
    const fs::path video = dir_ / "run" / "videos" / ("episode_" + std::to_string(id) + ".mp4");
    ASSERT_TRUE(fs::exists(video)) << video;
    EXPECT_EQ(cow::testing::videoFourcc(video), "avc1") << video;
    const int steps = stepsOf("run", id);
    ASSERT_GT(steps, 0);
    ASSERT_LE(steps, 20);
    cv::VideoCapture capture(video.string(), cv::CAP_FFMPEG);
    ASSERT_TRUE(capture.isOpened()) << video;
    int frames = 0;
    cv::Mat frame;
    while (capture.read(frame)) {
      ASSERT_EQ(frame.cols, kFrameWidth);
      ASSERT_EQ(frame.rows, kFrameHeight);
      ++frames;
    }
    EXPECT_EQ(frames, steps + kOutcomeFrames) << video;
    // Its thumbnail, the outcome frame at half size, and the run's report links both.
    const cv::Mat thumbnail = cv::imread(fs::path(video).replace_extension(".png").string());
    EXPECT_EQ(thumbnail.cols, kFrameWidth / 2);
    EXPECT_EQ(thumbnail.rows, kFrameHeight / 2);
    const std::string report = readFile(dir_ / "run" / "report.html");
    EXPECT_NE(report.find("videos/episode_" + std::to_string(id) + ".mp4"), std::string::npos);
    EXPECT_NE(report.find("data:image/png;base64,"), std::string::npos);
  }
  EXPECT_FALSE(fs::exists(dir_ / "run" / "videos" / "episode_2.mp4"));
}

TEST_F(VideoTest, VideosDoNotChangeTheResults) {
  const Result plain = eval("plain", "");
  ASSERT_EQ(plain.exit_code, 0) << plain.err;
  const Result filmed = eval("filmed", "--video 2");
  ASSERT_EQ(filmed.exit_code, 0) << filmed.err;
  const std::string a = readFile(dir_ / "plain" / "episodes.jsonl");
  EXPECT_EQ(std::count(a.begin(), a.end(), '\n'), 3);
  EXPECT_EQ(a, readFile(dir_ / "filmed" / "episodes.jsonl"));
  EXPECT_FALSE(fs::exists(dir_ / "plain" / "videos"));

  const Result picked = eval("picked", "--video-ids 2 --video-codec mpeg4");
  ASSERT_EQ(picked.exit_code, 0) << picked.err;
  EXPECT_EQ(a, readFile(dir_ / "picked" / "episodes.jsonl"));
  const fs::path video = dir_ / "picked" / "videos" / "episode_2.mp4";
  EXPECT_EQ(cow::testing::videoFourcc(video), "mp4v");
  cv::VideoCapture capture(video.string(), cv::CAP_FFMPEG);
  EXPECT_EQ(capture.get(cv::CAP_PROP_FRAME_COUNT), stepsOf("picked", 2) + kOutcomeFrames);
  EXPECT_FALSE(fs::exists(dir_ / "picked" / "videos" / "episode_0.mp4"));
}

// A user opens the report's video link in a browser: headless Chromium decodes the default
// (H.264) video at its size and length.
TEST_F(VideoTest, PlaysInHeadlessChromium) {
  ASSERT_TRUE(cow::testing::chromiumInstalled()) << cow::testing::kNoChromium;
  const Result r = eval("run", "--video 1");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const int steps = stepsOf("run", 0);
  ASSERT_GT(steps, 0);
  const fs::path page = dir_ / "play.html";
  std::ofstream(page)
      << "<html><body><video id=\"v\" src=\"run/videos/episode_0.mp4\" muted "
         "preload=\"auto\"></video><pre id=\"out\">waiting</pre><script>\n"
         "const v = document.getElementById('v'), out = document.getElementById('out');\n"
         "v.addEventListener('loadeddata', () => { out.textContent = 'decoded ' + v.videoWidth +"
         " 'x' + v.videoHeight + ' ' + v.duration.toFixed(1) + ' s'; });\n"
         "v.addEventListener('error', () => { out.textContent = 'error ' + v.error.code; });\n"
         "</script></body></html>\n";
  const fs::path dom = dir_ / "play-dom.html";
  const std::string command = cow::testing::headlessChromium(dir_ / "profile") +
                              " --virtual-time-budget=10000 --dump-dom file://" + page.string() +
                              " >" + dom.string() + " 2>" + (dir_ / "chromium.err").string();
  ASSERT_EQ(std::system(command.c_str()), 0) << readFile(dir_ / "chromium.err");
  char expected[64];
  std::snprintf(expected, sizeof expected, "decoded %dx%d %.1f s", kFrameWidth, kFrameHeight,
                (steps + kOutcomeFrames) / 10.0);
  EXPECT_NE(readFile(dom).find(expected), std::string::npos) << expected << "\n" << readFile(dom);
}

TEST_F(VideoTest, BadIdsOrCodecAreOneClearLine) {
  for (const char* ids : {"1,x", "7", "1,,2", "-1"}) {
    const Result r = eval(std::string("bad") + ids, std::string("--video-ids=") + ids);
    EXPECT_EQ(r.exit_code, 2) << ids;
    EXPECT_NE(r.err.find("--video-ids"), std::string::npos) << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
    EXPECT_FALSE(fs::exists(dir_ / (std::string("bad") + ids) / "episodes.jsonl")) << ids;
  }
  const Result r = eval("badcodec", "--video 1 --video-codec vp9");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--video-codec: 'vp9' is not a video codec (h264, mpeg4)"),
            std::string::npos)
      << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_FALSE(fs::exists(dir_ / "badcodec"));
}

}  // namespace
