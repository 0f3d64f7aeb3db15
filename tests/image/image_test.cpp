// The image decoder on the fuzzers' seed images (fuzz/make_seeds.py): pixels as the generator
// wrote them, whatever the format; scaling to a largest side; headers claiming more pixels than
// allowed refused before anything of their size is allocated.
#include "image/image.hpp"

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "engine/error.hpp"

namespace cow {
namespace {

const std::filesystem::path kSeeds = std::filesystem::path(COW_FUZZ_CORPUS_DIR) / "image";

std::string bytesOf(const std::string& name) {
  std::ifstream in(kSeeds / name, std::ios::binary);
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// make_seeds.py's gradient: channel c of pixel (x, y), in RGB order.
int gradient(int x, int y, int c) { return (x * 37 + y * 11 + c * 90) % 256; }

TEST(Image, PngAndBmpDecodeToTheWrittenPixels) {
  for (const char* name : {"rgb-8x6.png", "rgb-8x6.bmp"}) {
    const RgbImage image = decodeImage(bytesOf(name));
    ASSERT_EQ(image.width, 8) << name;
    ASSERT_EQ(image.height, 6) << name;
    ASSERT_EQ(image.rgb.size(), 8u * 6u * 3u) << name;
    for (int y = 0; y < 6; ++y)
      for (int x = 0; x < 8; ++x)
        for (int c = 0; c < 3; ++c)
          ASSERT_EQ(image.rgb[(y * 8 + x) * 3 + c], gradient(x, y, c))
              << name << " " << x << "," << y;
  }
  const RgbImage gray = readImage(kSeeds / "gray-5x3.png");  // grey becomes three equal channels
  ASSERT_EQ(gray.width, 5);
  EXPECT_EQ(gray.rgb[3 * 7 + 0], 7 * 17);
  EXPECT_EQ(gray.rgb[3 * 7 + 2], 7 * 17);
}

// JPEG is lossy (and this 8 x 6 gradient wraps around): its pixels are checked against OpenCV's
// own reading of the file, channel for channel, which catches a swapped channel order.
TEST(Image, JpegDecodesAsOpenCvReadsItInRgbOrder) {
  const RgbImage image = readImage(kSeeds / "rgb-8x6.jpg");
  const cv::Mat bgr = cv::imread((kSeeds / "rgb-8x6.jpg").string(), cv::IMREAD_COLOR);
  ASSERT_EQ(image.width, 8);
  ASSERT_EQ(image.height, 6);
  ASSERT_EQ(bgr.cols, 8);
  for (int y = 0; y < 6; ++y)
    for (int x = 0; x < 8; ++x)
      for (int c = 0; c < 3; ++c)
        ASSERT_EQ(image.rgb[(y * 8 + x) * 3 + c], bgr.at<cv::Vec3b>(y, x)[2 - c]) << x << "," << y;
}

TEST(Image, ALargerImageIsScaledToTheLargestSideAllowed) {
  const RgbImage image = decodeImage(bytesOf("rgb-8x6.png"), 4);
  ASSERT_EQ(image.width, 4);
  ASSERT_EQ(image.height, 3);
  for (int c = 0; c < 3; ++c) {
    // Area averaging: each pixel is the mean of a 2 x 2 block.
    const double mean =
        (gradient(2, 2, c) + gradient(3, 2, c) + gradient(2, 3, c) + gradient(3, 3, c)) / 4.0;
    EXPECT_NEAR(image.rgb[(1 * 4 + 1) * 3 + c], mean, 1.0) << c;
  }
  EXPECT_EQ(decodeImage(bytesOf("rgb-8x6.png"), 8).width, 8);  // fits already: untouched
}

// A 70-byte PNG claiming 100000 x 100000 pixels, and a BMP claiming 44033 x 23814 (1 G pixels,
// which OpenCV's own limit lets through and would allocate 3 GB for).
TEST(Image, HeadersClaimingTooManyPixelsAreRefused) {
  for (const char* name : {"claims-100000x100000.png", "claims-44033x23814.bmp"}) {
    EXPECT_TRUE(decodeImage(bytesOf(name)).empty()) << name;
    try {
      readImage(kSeeds / name);
      ADD_FAILURE() << name << ": no error";
    } catch (const Error& e) {
      EXPECT_EQ(std::string(e.what()),
                (kSeeds / name).string() +
                    ": cannot be read as an image (PNG, JPEG, BMP or PNM of at most 64 "
                    "megapixels)");
    }
  }
  // The same refusal from each format's own header: a JPEG's frame, a PNM's text.
  std::string jpeg = bytesOf("rgb-8x6.jpg");
  const size_t frame = jpeg.find("\xFF\xC0");
  ASSERT_NE(frame, std::string::npos);
  ASSERT_FALSE(decodeImage(jpeg).empty());
  // 10000 x 10000: within OpenCV's own limit, which would decode it (300 MB, grey past the data).
  jpeg.replace(frame + 5, 4, "\x27\x10\x27\x10");
  EXPECT_TRUE(decodeImage(jpeg).empty());
  EXPECT_TRUE(decodeImage(std::string("P6\n# big\n9000 9000\n255\n") + "abc").empty());
  EXPECT_FALSE(decodeImage(std::string("P6 # small\n2 1\n255\n") + "abcdef").empty());
  // A PNM header is read strictly: leading zeros, over 9 digits, or a number not ended by
  // whitespace could be read as other numbers by the decoder (a fuzzer's input, kept as a seed).
  EXPECT_TRUE(decodeImage(bytesOf("pnm-leading-zeros-gigapixel.pgm")).empty());
  EXPECT_TRUE(decodeImage(std::string("P6 02 1\n255\n") + "abcdef").empty());
  EXPECT_TRUE(decodeImage(std::string("P6 2 1x\n255\n") + "abcdef").empty());
  EXPECT_TRUE(decodeImage(std::string("P6 0000000002 1\n255\n") + "abcdef").empty());
  EXPECT_TRUE(decodeImage(std::string("P6 2#c\n1\n255\n") + "abcdef").empty());
  EXPECT_TRUE(decodeImage("").empty());
  // "P5" without the whitespace OpenCV's PNM signature needs: OpenCV would hand these bytes to
  // another decoder (here the DICOM reader, by "DICM" at byte 128, which aborts).
  EXPECT_TRUE(decodeImage(bytesOf("not-pnm-but-dicom.bin")).empty());
  EXPECT_TRUE(decodeImage("not an image").empty());
  try {
    readImage(kSeeds / "absent.png");
    ADD_FAILURE() << "no error";
  } catch (const Error& e) {
    EXPECT_EQ(std::string(e.what()), (kSeeds / "absent.png").string() + ": no such file");
  }
}

}  // namespace
}  // namespace cow
