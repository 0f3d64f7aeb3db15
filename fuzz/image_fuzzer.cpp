// Images (PNG, JPEG, BMP, PNM... as the CLIP commands and catalog textures read them). A
// decoded image has the size it says, within the side it was allowed.
#include <opencv2/core/utils/logger.hpp>

#include "fuzz/fuzz_input.hpp"
#include "image/image.hpp"

// As `cow` does: the codecs' own complaints about broken files do not print.
extern "C" int LLVMFuzzerInitialize(int*, char***) {
  cv::utils::logging::setLogLevel(cv::utils::logging::LOG_LEVEL_SILENT);
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace cow;
  for (const int32_t max_side : {0, 16}) {
    const RgbImage image = decodeImage(fuzz::asText(data, size), max_side);
    if (image.empty()) continue;
    fuzz::require(image.width > 0 && image.height > 0 &&
                      image.rgb.size() == static_cast<size_t>(image.width) * image.height * 3,
                  "a decoded image's pixels do not match its size");
    fuzz::require(max_side == 0 || (image.width <= max_side && image.height <= max_side),
                  "a decoded image is larger than allowed");
  }
  return 0;
}
