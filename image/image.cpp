#include "image/image.hpp"

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <fstream>
#include <iterator>
#include <limits>
#include <optional>
#include <system_error>

#include "engine/error.hpp"

namespace cow {
namespace {

// The most pixels an image may claim: 64 MP (an 8192 x 8192 photo, 192 MB decoded). OpenCV's
// own limit, 2^30 pixels, lets a 200-byte BMP ask for 3 GB.
constexpr uint64_t kMaxPixels = uint64_t{1} << 26;

struct Size {
  uint64_t width = 0, height = 0;
};

uint32_t bigEndian(std::string_view b, size_t at, int bytes) {
  uint32_t v = 0;
  for (int i = 0; i < bytes; ++i) v = v << 8 | static_cast<uint8_t>(b[at + i]);
  return v;
}
uint32_t littleEndian(std::string_view b, size_t at, int bytes) {
  uint32_t v = 0;
  for (int i = bytes - 1; i >= 0; --i) v = v << 8 | static_cast<uint8_t>(b[at + i]);
  return v;
}

std::optional<Size> pngSize(std::string_view b) {
  if (b.size() < 24 || b.substr(12, 4) != "IHDR") return std::nullopt;
  return Size{bigEndian(b, 16, 4), bigEndian(b, 20, 4)};
}

std::optional<Size> bmpSize(std::string_view b) {
  if (b.size() < 26) return std::nullopt;
  if (littleEndian(b, 14, 4) == 12) return Size{littleEndian(b, 18, 2), littleEndian(b, 20, 2)};
  // Signed: a negative height is a top-down image.
  const auto magnitude = [](uint32_t v) {
    const int64_t s = static_cast<int32_t>(v);
    return static_cast<uint64_t>(s < 0 ? -s : s);
  };
  return Size{magnitude(littleEndian(b, 18, 4)), magnitude(littleEndian(b, 22, 4))};
}

// PNM: "P1".."P6", then width and height as decimals, with whitespace and # comments between.
std::optional<Size> pnmSize(std::string_view b) {
  // A strict reading, so that no decoder can read other numbers from the same bytes: each number
  // a run of at most 9 digits without a leading zero, then whitespace. (OpenCV
  // allocated a gigapixel for the 33 bytes "P5 000000000001812P580479...", which a 12-digit
  // cut-off had read as 1 x 812.)
  size_t at = 2;
  uint64_t values[2] = {0, 0};
  for (uint64_t& value : values) {
    while (at < b.size() && (std::isspace(static_cast<unsigned char>(b[at])) || b[at] == '#')) {
      if (b[at] == '#')
        while (at < b.size() && b[at] != '\n') ++at;
      else
        ++at;
    }
    const size_t start = at;
    while (at < b.size() && std::isdigit(static_cast<unsigned char>(b[at])))
      value = value * 10 + static_cast<uint64_t>(b[at++] - '0');
    const size_t digits = at - start;
    if (digits == 0 || digits > 9 || (digits > 1 && b[start] == '0')) return std::nullopt;
    if (at >= b.size() || !std::isspace(static_cast<unsigned char>(b[at]))) return std::nullopt;
  }
  return Size{values[0], values[1]};
}

// JPEG: the size is in the first start-of-frame segment; the segments before it are skipped.
std::optional<Size> jpegSize(std::string_view b) {
  size_t at = 2;
  while (at + 4 <= b.size()) {
    if (static_cast<uint8_t>(b[at]) != 0xFF) return std::nullopt;
    const uint8_t marker = static_cast<uint8_t>(b[at + 1]);
    if (marker == 0xFF) {  // fill byte
      ++at;
      continue;
    }
    if (marker == 0x01 || (marker >= 0xD0 && marker <= 0xD8)) {  // no length
      at += 2;
      continue;
    }
    const uint32_t length = bigEndian(b, at + 2, 2);
    const bool frame =
        marker >= 0xC0 && marker <= 0xCF && marker != 0xC4 && marker != 0xC8 && marker != 0xCC;
    if (frame) {
      if (at + 9 > b.size()) return std::nullopt;
      return Size{bigEndian(b, at + 7, 2), bigEndian(b, at + 5, 2)};
    }
    if (length < 2) return std::nullopt;
    at += 2 + length;
  }
  return std::nullopt;
}

// The size an image's header claims, for the formats cow reads (PNG, JPEG, BMP, PNM); nullopt
// for any other format or a header too short to tell. Each signature is the one OpenCV picks
// its decoder by, so these bytes reach that decoder and no other (a "P55" file once went on to
// the DICOM reader, which aborts the process on a malformed file).
std::optional<Size> claimedSize(std::string_view b) {
  if (b.size() >= 8 && b.substr(0, 8) == "\x89PNG\r\n\x1a\n") return pngSize(b);
  if (b.size() >= 3 && b.substr(0, 3) == "\xFF\xD8\xFF") return jpegSize(b);
  if (b.size() >= 2 && b.substr(0, 2) == "BM") return bmpSize(b);
  if (b.size() >= 3 && b[0] == 'P' && b[1] >= '1' && b[1] <= '6' &&
      std::isspace(static_cast<unsigned char>(b[2])))
    return pnmSize(b);
  return std::nullopt;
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
  // Only the formats the header check knows reach a decoder, and only within the pixel limit.
  const std::optional<Size> size = claimedSize(bytes);
  if (!size || size->width == 0 || size->height == 0 || size->width > kMaxPixels ||
      size->width * size->height > kMaxPixels)
    return {};
  const cv::Mat raw(1, static_cast<int>(bytes.size()), CV_8UC1, const_cast<char*>(bytes.data()));
  cv::Mat bgr;
  try {
    bgr = cv::imdecode(raw, cv::IMREAD_COLOR);
  } catch (const cv::Exception&) {
    return {};  // OpenCV refuses what it cannot hold
  }
  // The decoder must agree with the header the limit was checked on.
  if (static_cast<uint64_t>(bgr.cols) * static_cast<uint64_t>(bgr.rows) > kMaxPixels) return {};
  return fromBgr(bgr, max_side);
}

RgbImage readImage(const std::filesystem::path& path) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) throw Error(path.string(), "no such file");
  std::ifstream in(path, std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (!in && !in.eof()) throw Error(path.string(), "cannot be read");
  RgbImage image = decodeImage(bytes);
  if (image.empty())
    throw Error(path.string(),
                "cannot be read as an image (PNG, JPEG, BMP or PNM of at most 64 megapixels)");
  return image;
}

std::vector<uint8_t> encodePng(const RgbImage& image) {
  // OpenCV holds BGR: swap the channels of a copy.
  cv::Mat bgr(image.height, image.width, CV_8UC3);
  cv::cvtColor(cv::Mat(image.height, image.width, CV_8UC3, const_cast<uint8_t*>(image.rgb.data())),
               bgr, cv::COLOR_RGB2BGR);
  std::vector<uint8_t> png;
  cv::imencode(".png", bgr, png);
  return png;
}

}  // namespace cow
