// Helpers for the tests that read videos back.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>

#include <opencv2/videoio.hpp>

namespace cow::testing {

// A video's codec as its four-character code, as OpenCV's FFmpeg reader reports it ("avc1" for
// H.264, "mp4v" for MPEG-4 Part 2).
inline std::string videoFourcc(const std::filesystem::path& path) {
  cv::VideoCapture capture(path.string(), cv::CAP_FFMPEG);
  const auto code = static_cast<uint32_t>(capture.get(cv::CAP_PROP_FOURCC));
  std::string text;
  for (int i = 0; i < 4; ++i) text += static_cast<char>((code >> (8 * i)) & 0xFF);
  return text;
}

}  // namespace cow::testing
