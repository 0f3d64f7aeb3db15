// Video in an MP4 file through FFmpeg's libavcodec and libavformat: H.264 (x264), which
// browsers play, or MPEG-4 Part 2, cheaper to encode.
//
// Each writer encodes on the calling thread (one encoder thread, no slice or frame threads):
// callers that write many videos at once parallelize across writers, which keeps every core busy
// without oversubscribing them. Quality is fixed (a constant rate factor or quantizer), so it does
// not depend on the content or on how many frames a video has.
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <string_view>

#include <opencv2/core.hpp>

namespace cow {

enum class VideoCodec { kH264, kMpeg4 };

// "h264" or "mpeg4"; raises cow::Error naming `where` otherwise.
VideoCodec parseVideoCodec(std::string_view name, std::string_view where);
const char* videoCodecName(VideoCodec codec);

struct Mp4WriterOptions {
  VideoCodec codec = VideoCodec::kH264;
  double fps = 10;
  // H.264: x264's constant rate factor, 0 (lossless) to 51, with its fastest preset.
  int32_t h264_crf = 26;
  // MPEG-4: the quantizer, 2 (best) to 31, each block predicted from the same place in the
  // previous frame (no motion search: much less work, still cheap where nothing moves).
  int32_t mpeg4_quantizer = 8;
  // A keyframe at least this often, so a player can seek.
  int32_t keyframe_interval = 30;
};

class Mp4Writer {
 public:
  // Opens `path` for a width x height video (both even, as 4:2:0 chroma needs). Raises
  // cow::Error naming the file when it cannot be created or the encoder refuses the settings.
  Mp4Writer(const std::filesystem::path& path, int32_t width, int32_t height,
            Mp4WriterOptions options = {});
  // Finishes the file when finish() was not called (an error then is not reported).
  ~Mp4Writer();
  Mp4Writer(const Mp4Writer&) = delete;
  Mp4Writer& operator=(const Mp4Writer&) = delete;

  // Appends one frame: CV_8UC3, BGR, width x height. Raises cow::Error naming the file on a
  // wrong frame or a failed write.
  void write(const cv::Mat& bgr);
  // Flushes the encoder and writes the MP4 index; the file is complete after this.
  void finish();

  int64_t frames() const;
  const std::filesystem::path& path() const;

 private:
  struct State;
  std::unique_ptr<State> state_;
};

}  // namespace cow
