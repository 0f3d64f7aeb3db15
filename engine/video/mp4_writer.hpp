// MPEG-4 Part 2 video in an MP4 file, through FFmpeg's libavcodec and libavformat.
//
// Each writer encodes on the calling thread (one encoder thread, no slice threads): callers
// that write many videos at once parallelize across writers, which keeps every core busy
// without oversubscribing them. Frames are coded at a fixed quantizer, so quality does not
// depend on the content or on how many frames a video has.
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>

#include <opencv2/core.hpp>

namespace cow {

struct Mp4WriterOptions {
  double fps = 10;
  // MPEG-4 quantizer, 2 (best) to 31. 5 keeps text and thin lines clean.
  int32_t quantizer = 5;
  // A keyframe every this many frames, so a player can seek.
  int32_t keyframe_interval = 10;
  // Search for motion between frames. Off, each block is predicted from the same place in the
  // previous frame: much less work, and still cheap for the parts that do not move.
  bool motion_search = false;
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
