#include "video/mp4_writer.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <mutex>
#include <string>

#include <opencv2/imgproc.hpp>

extern "C" {
#include <libavcodec/avcodec.h>
#include <libavformat/avformat.h>
#include <libavutil/dict.h>
#include <libavutil/error.h>
#include <libavutil/log.h>
}

#include "engine/error.hpp"

namespace cow {

namespace {

std::string avError(int code) {
  char text[AV_ERROR_MAX_STRING_SIZE] = {};
  av_strerror(code, text, sizeof text);
  return text;
}

}  // namespace

VideoCodec parseVideoCodec(std::string_view name, std::string_view where) {
  if (name == "h264") return VideoCodec::kH264;
  if (name == "mpeg4") return VideoCodec::kMpeg4;
  throw Error(std::string(where), "'" + std::string(name) + "' is not a video codec (h264, mpeg4)");
}

const char* videoCodecName(VideoCodec codec) {
  return codec == VideoCodec::kH264 ? "h264" : "mpeg4";
}

struct Mp4Writer::State {
  std::filesystem::path path;
  int32_t width = 0, height = 0;
  int32_t quality = 0;  // MPEG-4: lambda of the fixed quantizer, set on every frame
  AVFormatContext* format = nullptr;
  AVCodecContext* codec = nullptr;
  AVStream* stream = nullptr;
  AVFrame* frame = nullptr;
  AVPacket* packet = nullptr;
  cv::Mat yuv;  // I420: the Y plane, then U, then V
  int64_t frames = 0;
  bool header_written = false, finished = false;

  [[noreturn]] void fail(const std::string& what) const { throw Error(path.string(), what); }

  // Sends `input` (nullptr: flush) and writes every packet the encoder hands back.
  void encode(const AVFrame* input) {
    int rc = avcodec_send_frame(codec, input);
    if (rc < 0) fail("video encoding failed: " + avError(rc));
    while ((rc = avcodec_receive_packet(codec, packet)) == 0) {
      av_packet_rescale_ts(packet, codec->time_base, stream->time_base);
      packet->stream_index = stream->index;
      rc = av_interleaved_write_frame(format, packet);
      if (rc < 0) fail("cannot write the video: " + avError(rc));
    }
    if (rc != AVERROR(EAGAIN) && rc != AVERROR_EOF) fail("video encoding failed: " + avError(rc));
  }

  void release() {
    if (format && format->pb) avio_closep(&format->pb);
    avformat_free_context(format);
    avcodec_free_context(&codec);
    av_frame_free(&frame);
    av_packet_free(&packet);
    format = nullptr;
  }
};

Mp4Writer::Mp4Writer(const std::filesystem::path& path, int32_t width, int32_t height,
                     Mp4WriterOptions options)
    : state_(std::make_unique<State>()) {
  State& s = *state_;
  s.path = path;
  s.width = width;
  s.height = height;
  if (width < 2 || height < 2 || width % 2 != 0 || height % 2 != 0)
    s.fail("video size " + std::to_string(width) + "x" + std::to_string(height) +
           " must be even and at least 2x2");
  const bool h264 = options.codec == VideoCodec::kH264;
  if (h264 && (options.h264_crf < 0 || options.h264_crf > 51))
    s.fail("H.264 constant rate factor " + std::to_string(options.h264_crf) + " is not in 0..51");
  if (!h264 && (options.mpeg4_quantizer < 2 || options.mpeg4_quantizer > 31))
    s.fail("MPEG-4 quantizer " + std::to_string(options.mpeg4_quantizer) + " is not in 2..31");
  if (!(options.fps > 0)) s.fail("frame rate must be positive");
  try {
    int rc = avformat_alloc_output_context2(&s.format, nullptr, "mp4", path.c_str());
    if (rc < 0 || !s.format) s.fail("cannot set up an MP4 file: " + avError(rc));
    const AVCodec* encoder =
        h264 ? avcodec_find_encoder_by_name("libx264") : avcodec_find_encoder(AV_CODEC_ID_MPEG4);
    if (!encoder)
      s.fail(std::string("this FFmpeg has no ") + (h264 ? "x264" : "MPEG-4") + " encoder");
    s.stream = avformat_new_stream(s.format, nullptr);
    s.codec = avcodec_alloc_context3(encoder);
    s.frame = av_frame_alloc();
    s.packet = av_packet_alloc();
    if (!s.stream || !s.codec || !s.frame || !s.packet) s.fail("out of memory");

    // FFmpeg's notes go to stderr for every file; only its errors are worth showing.
    static std::once_flag quiet;
    std::call_once(quiet, [] { av_log_set_level(AV_LOG_ERROR); });
    // Frame times count frames exactly: the rate as a reduced fraction (7.5 is 15/2).
    const AVRational rate = av_d2q(options.fps, 100000);
    AVCodecContext& c = *s.codec;
    c.width = width;
    c.height = height;
    c.pix_fmt = AV_PIX_FMT_YUV420P;
    c.framerate = rate;
    c.time_base = av_inv_q(rate);
    c.gop_size = std::max(1, options.keyframe_interval);
    c.max_b_frames = 0;
    c.thread_count = 1;
    // What cv::cvtColor's BGR to I420 gives: BT.601, limited range. Tagged, so players agree.
    c.colorspace = AVCOL_SPC_SMPTE170M;
    c.color_primaries = AVCOL_PRI_SMPTE170M;
    c.color_trc = AVCOL_TRC_SMPTE170M;
    c.color_range = AVCOL_RANGE_MPEG;
    if (s.format->oformat->flags & AVFMT_GLOBALHEADER) c.flags |= AV_CODEC_FLAG_GLOBAL_HEADER;
    AVDictionary* settings = nullptr;
    if (h264) {
      // No lookahead and no frame delay: a frame is coded when it is written.
      av_dict_set(&settings, "preset", "ultrafast", 0);
      av_dict_set(&settings, "tune", "zerolatency", 0);
      av_dict_set_int(&settings, "crf", options.h264_crf, 0);
    } else {
      c.flags |= AV_CODEC_FLAG_QSCALE;
      c.global_quality = FF_QP2LAMBDA * options.mpeg4_quantizer;
      s.quality = c.global_quality;
      av_dict_set(&settings, "motion_est", "zero", 0);
    }
    rc = avcodec_open2(s.codec, encoder, &settings);
    av_dict_free(&settings);
    if (rc < 0) s.fail("the video encoder refused the settings: " + avError(rc));
    rc = avcodec_parameters_from_context(s.stream->codecpar, s.codec);
    if (rc < 0) s.fail("cannot set up the video stream: " + avError(rc));
    s.stream->time_base = c.time_base;
    s.stream->avg_frame_rate = rate;

    s.frame->format = c.pix_fmt;
    s.frame->width = width;
    s.frame->height = height;
    rc = av_frame_get_buffer(s.frame, 0);
    if (rc < 0) s.fail("out of memory: " + avError(rc));

    rc = avio_open(&s.format->pb, path.c_str(), AVIO_FLAG_WRITE);
    if (rc < 0) s.fail("cannot create the file: " + avError(rc));
    rc = avformat_write_header(s.format, nullptr);
    if (rc < 0) s.fail("cannot write the MP4 header: " + avError(rc));
    s.header_written = true;
  } catch (...) {
    s.release();
    throw;
  }
}

Mp4Writer::~Mp4Writer() {
  if (!state_) return;
  try {
    finish();
  } catch (const Error&) {
    // A destructor cannot report; callers that need to know call finish().
  }
  state_->release();
}

void Mp4Writer::write(const cv::Mat& bgr) {
  State& s = *state_;
  if (s.finished) s.fail("frame written after the video was finished");
  if (bgr.type() != CV_8UC3 || bgr.cols != s.width || bgr.rows != s.height)
    s.fail("frame is not " + std::to_string(s.width) + "x" + std::to_string(s.height) +
           " BGR 8-bit");
  cv::cvtColor(bgr, s.yuv, cv::COLOR_BGR2YUV_I420);
  // A new buffer only while the encoder still holds the last frame's.
  AVFrame* frame = s.frame;
  const int rc = av_frame_make_writable(frame);
  if (rc < 0) s.fail("out of memory: " + avError(rc));
  const uint8_t* plane = s.yuv.data;
  for (int p = 0; p < 3; ++p) {
    const int w = p == 0 ? s.width : s.width / 2, h = p == 0 ? s.height : s.height / 2;
    for (int row = 0; row < h; ++row)
      std::memcpy(frame->data[p] + static_cast<ptrdiff_t>(row) * frame->linesize[p],
                  plane + static_cast<ptrdiff_t>(row) * w, static_cast<size_t>(w));
    plane += static_cast<ptrdiff_t>(w) * h;
  }
  frame->pts = s.frames;
  frame->quality = s.quality;  // 0 (unused) for H.264
  s.encode(frame);
  ++s.frames;
}

void Mp4Writer::finish() {
  State& s = *state_;
  if (s.finished || !s.header_written) return;
  s.finished = true;
  s.encode(nullptr);
  const int rc = av_write_trailer(s.format);
  if (rc < 0) s.fail("cannot finish the MP4 file: " + avError(rc));
  avio_closep(&s.format->pb);
}

int64_t Mp4Writer::frames() const { return state_->frames; }
const std::filesystem::path& Mp4Writer::path() const { return state_->path; }

}  // namespace cow
