#include "image/image.hpp"

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <stdlib.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <system_error>

#include "engine/error.hpp"

namespace cow {
namespace {

// The most pixels an image may claim: 64 MP (a 8192 x 8192 photo), 192 MB decoded. OpenCV's
// own default, 2^30, would let a 70-byte PNG ask for 3 GB. OpenCV reads the limit once, at its
// first decode; a value set in the environment stays the user's.
constexpr const char* kMaxPixels = "67108864";

void limitImageSize() {
  static const bool once = [] {
    return ::setenv("OPENCV_IO_MAX_IMAGE_PIXELS", kMaxPixels, 0) == 0;
  }();
  (void)once;
}

RgbImage fromBgr(cv::Mat bgr, int32_t max_side) {
  if (bgr.empty()) return {};
  if (max_side > 0 && (bgr.cols > max_side || bgr.rows > max_side)) {
    const double s = static_cast<double>(max_side) / std::max(bgr.cols, bgr.rows);
    cv::Mat small;
    cv::resize(bgr, small,
               cv::Size(std::max(1, static_cast<int>(std::lround(bgr.cols * s))),
                        std::max(1, static_cast<int>(std::lround(bgr.rows * s)))),
               0, 0, cv::INTER_AREA);
    bgr = small;
  }
  cv::Mat rgb;
  cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);
  RgbImage image{rgb.cols, rgb.rows, std::vector<uint8_t>(rgb.total() * 3)};
  const size_t row_bytes = static_cast<size_t>(rgb.cols) * 3;
  for (int r = 0; r < rgb.rows; ++r)
    std::copy_n(rgb.ptr<uint8_t>(r), row_bytes, image.rgb.data() + r * row_bytes);
  return image;
}

}  // namespace

RgbImage decodeImage(std::string_view bytes, int32_t max_side) {
  if (bytes.empty() || bytes.size() > static_cast<size_t>(std::numeric_limits<int>::max()))
    return {};
  limitImageSize();
  const cv::Mat raw(1, static_cast<int>(bytes.size()), CV_8UC1, const_cast<char*>(bytes.data()));
  cv::Mat bgr;
  try {
    bgr = cv::imdecode(raw, cv::IMREAD_COLOR);
  } catch (const cv::Exception&) {
    return {};  // OpenCV refuses what it cannot hold
  }
  return fromBgr(bgr, max_side);
}

RgbImage readImage(const std::filesystem::path& path) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) throw Error(path.string(), "no such file");
  limitImageSize();
  cv::Mat bgr;
  try {
    bgr = cv::imread(path.string(), cv::IMREAD_COLOR);
  } catch (const cv::Exception&) {
    bgr.release();  // e.g. a header claiming 100000 x 100000 pixels
  }
  RgbImage image = fromBgr(bgr, 0);
  if (image.empty()) throw Error(path.string(), "cannot be read as an image (PNG, JPEG...)");
  return image;
}

}  // namespace cow
