// Mp4Writer, H.264 and MPEG-4: what it writes decodes back with OpenCV's FFmpeg reader at the
// size, frame count, frame rate and colours written, in the codec asked for; bad sizes, settings,
// frames and paths are one-line errors naming the file.
#include "video/mp4_writer.hpp"

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "tests/support/test_support.hpp"
#include "tests/support/video_support.hpp"

namespace cow {
namespace {

using testing::errorOf;
using testing::TempDir;
using testing::videoFourcc;

constexpr int kWidth = 160, kHeight = 96;

// Four flat quadrants (blue, green, red, grey) and a white square that moves 4 pixels a frame.
cv::Mat testFrame(int index) {
  cv::Mat frame(kHeight, kWidth, CV_8UC3);
  frame(cv::Rect(0, 0, kWidth / 2, kHeight / 2)).setTo(cv::Scalar(200, 40, 30));
  frame(cv::Rect(kWidth / 2, 0, kWidth / 2, kHeight / 2)).setTo(cv::Scalar(30, 190, 50));
  frame(cv::Rect(0, kHeight / 2, kWidth / 2, kHeight / 2)).setTo(cv::Scalar(40, 30, 210));
  frame(cv::Rect(kWidth / 2, kHeight / 2, kWidth / 2, kHeight / 2))
      .setTo(cv::Scalar(128, 128, 128));
  cv::rectangle(frame, cv::Rect(8 + 4 * index, 36, 16, 16), cv::Scalar(255, 255, 255), -1);
  return frame;
}

std::vector<cv::Mat> decode(const std::filesystem::path& path, double* fps = nullptr) {
  cv::VideoCapture capture(path.string(), cv::CAP_FFMPEG);
  EXPECT_TRUE(capture.isOpened()) << path;
  if (fps) *fps = capture.get(cv::CAP_PROP_FPS);
  std::vector<cv::Mat> frames;
  for (cv::Mat frame; capture.read(frame);) frames.push_back(frame.clone());
  return frames;
}

double meanAbsDifference(const cv::Mat& a, const cv::Mat& b) {
  cv::Mat diff;
  cv::absdiff(a, b, diff);
  const cv::Scalar m = cv::mean(diff);
  return (m[0] + m[1] + m[2]) / 3;
}

TEST(Mp4WriterTest, FramesDecodeBackAsWritten) {
  for (const VideoCodec codec : {VideoCodec::kH264, VideoCodec::kMpeg4}) {
    SCOPED_TRACE(videoCodecName(codec));
    TempDir dir;
    const std::filesystem::path path = dir.path() / "clip.mp4";
    Mp4WriterOptions options;
    options.codec = codec;
    options.h264_crf = 12;
    options.mpeg4_quantizer = 3;
    options.keyframe_interval = 10;
    constexpr int kFrames = 25;  // past two keyframe intervals
    {
      Mp4Writer writer(path, kWidth, kHeight, options);
      for (int i = 0; i < kFrames; ++i) writer.write(testFrame(i));
      EXPECT_EQ(writer.frames(), kFrames);
      writer.finish();
    }
    EXPECT_EQ(videoFourcc(path), codec == VideoCodec::kH264 ? "avc1" : "mp4v");
    double fps = 0;
    const std::vector<cv::Mat> frames = decode(path, &fps);
    ASSERT_EQ(frames.size(), size_t{kFrames});
    EXPECT_NEAR(fps, 10.0, 1e-6);
    for (int i = 0; i < kFrames; ++i) {
      ASSERT_EQ(frames[i].size(), cv::Size(kWidth, kHeight));
      const cv::Mat expected = testFrame(i);
      EXPECT_LT(meanAbsDifference(frames[i], expected), 3.0) << "frame " << i;
      // Colours survive the BT.601 round trip (a swapped chroma plane or a full-range mix-up
      // would move them by tens of levels); points away from edges, where chroma is flat.
      for (const cv::Point p :
           {cv::Point(70, 10), cv::Point(130, 10), cv::Point(20, 80), cv::Point(130, 80)}) {
        const cv::Vec3b got = frames[i].at<cv::Vec3b>(p), want = expected.at<cv::Vec3b>(p);
        for (int c = 0; c < 3; ++c)
          EXPECT_NEAR(got[c], want[c], 6) << "frame " << i << " at " << p << " channel " << c;
      }
      // The moving square is where it was drawn.
      EXPECT_GT(frames[i].at<cv::Vec3b>(44, 16 + 4 * i)[0], 230) << "frame " << i;
    }
  }
}

TEST(Mp4WriterTest, CoarserQualityMeansSmallerFile) {
  for (const VideoCodec codec : {VideoCodec::kH264, VideoCodec::kMpeg4}) {
    SCOPED_TRACE(videoCodecName(codec));
    TempDir dir;
    std::uintmax_t sizes[2] = {};
    for (int k = 0; k < 2; ++k) {
      Mp4WriterOptions options;
      options.codec = codec;
      options.h264_crf = k == 0 ? 10 : 40;
      options.mpeg4_quantizer = k == 0 ? 2 : 20;
      const std::filesystem::path path = dir.path() / (k == 0 ? "fine.mp4" : "coarse.mp4");
      Mp4Writer writer(path, kWidth, kHeight, options);
      cv::Mat noise(kHeight, kWidth, CV_8UC3);
      for (int i = 0; i < 5; ++i) {
        cv::randu(noise, 0, 255);
        writer.write(noise);
      }
      writer.finish();
      sizes[k] = std::filesystem::file_size(path);
    }
    EXPECT_GT(sizes[0], 2 * sizes[1]);
  }
}

TEST(Mp4WriterTest, FrameRateIsStored) {
  TempDir dir;
  const std::filesystem::path path = dir.path() / "slow.mp4";
  Mp4WriterOptions options;
  options.fps = 7.5;
  {
    Mp4Writer writer(path, kWidth, kHeight, options);
    for (int i = 0; i < 6; ++i) writer.write(testFrame(i));
  }  // finished by the destructor
  double fps = 0;
  EXPECT_EQ(decode(path, &fps).size(), 6u);
  EXPECT_NEAR(fps, 7.5, 1e-6);
}

TEST(Mp4WriterTest, BadInputIsOneLineNamingTheFile) {
  TempDir dir;
  const std::filesystem::path path = dir.path() / "bad.mp4";
  std::string e = errorOf([&] { Mp4Writer(path, 161, 96); });
  EXPECT_NE(e.find(path.string()), std::string::npos) << e;
  EXPECT_NE(e.find("161x96 must be even"), std::string::npos) << e;
  Mp4WriterOptions options;
  options.h264_crf = 52;
  e = errorOf([&] { Mp4Writer(path, kWidth, kHeight, options); });
  EXPECT_NE(e.find("constant rate factor 52 is not in 0..51"), std::string::npos) << e;
  options.codec = VideoCodec::kMpeg4;
  options.mpeg4_quantizer = 40;
  e = errorOf([&] { Mp4Writer(path, kWidth, kHeight, options); });
  EXPECT_NE(e.find("quantizer 40 is not in 2..31"), std::string::npos) << e;
  EXPECT_EQ(errorOf([] { parseVideoCodec("vp9", "--video-codec"); }),
            "--video-codec: 'vp9' is not a video codec (h264, mpeg4)");
  EXPECT_EQ(parseVideoCodec("mpeg4", "x"), VideoCodec::kMpeg4);
  EXPECT_STREQ(videoCodecName(parseVideoCodec("h264", "x")), "h264");
  const std::filesystem::path nowhere = dir.path() / "no" / "such" / "dir" / "x.mp4";
  e = errorOf([&] { Mp4Writer(nowhere, kWidth, kHeight); });
  EXPECT_NE(e.find(nowhere.string()), std::string::npos) << e;
  EXPECT_NE(e.find("cannot create the file"), std::string::npos) << e;
  EXPECT_FALSE(std::filesystem::exists(nowhere));

  Mp4Writer writer(path, kWidth, kHeight);
  e = errorOf([&] { writer.write(cv::Mat(kHeight, kWidth + 2, CV_8UC3, cv::Scalar(0))); });
  EXPECT_NE(e.find("frame is not 160x96 BGR 8-bit"), std::string::npos) << e;
  e = errorOf([&] { writer.write(cv::Mat(kHeight, kWidth, CV_8UC1, cv::Scalar(0))); });
  EXPECT_NE(e.find("frame is not 160x96"), std::string::npos) << e;
  EXPECT_EQ(e.find('\n'), std::string::npos) << e;
  // The frames that were good are still written.
  writer.write(testFrame(0));
  writer.finish();
  EXPECT_EQ(decode(path).size(), 1u);
  e = errorOf([&] { writer.write(testFrame(1)); });
  EXPECT_NE(e.find("after the video was finished"), std::string::npos) << e;
}

}  // namespace
}  // namespace cow
