#include "systems/clip_features.hpp"

#include <tbb/parallel_for.h>

#include <algorithm>

#include "components/observation.hpp"
#include "engine/trace.hpp"
#include "nn/image_preprocess.hpp"

namespace cow {
namespace {

// Frames per encoder call: bounds the pixel and activation buffers while keeping the GEMMs large.
constexpr int32_t kFramesPerCall = 64;

}  // namespace

void ClipFeatureSystem::addColumns(Table& table) const {
  table.add(kClipFeatures, {model_.embedDim()});
}

int64_t ClipFeatureSystem::run(int32_t width, int32_t height, std::span<const int32_t> drawn,
                               Table& table) {
  collectActiveSlots(drawn, slots_);
  const int32_t size = model_.imageSize(), dim = model_.embedDim();
  const size_t image_floats = 3 * static_cast<size_t>(size) * static_cast<size_t>(size);
  const size_t frame_bytes = 3 * static_cast<size_t>(width) * static_cast<size_t>(height);
  const std::span<const uint8_t> rgb = table.get(kRgb);
  const std::span<float> out = table.get(kClipFeatures);
  const auto total = static_cast<int32_t>(slots_.size());
  for (int32_t i0 = 0; i0 < total; i0 += kFramesPerCall) {
    const int32_t n = std::min(kFramesPerCall, total - i0);
    pixels_.resize(std::max(pixels_.size(), static_cast<size_t>(n) * image_floats));
    features_.resize(std::max(features_.size(), static_cast<size_t>(n) * dim));
    tbb::parallel_for(
        int32_t{0}, n, traced([&](int32_t i) {
          const auto slot = static_cast<size_t>(slots_[static_cast<size_t>(i0 + i)]);
          nn::clipPreprocess(
              rgb.subspan(slot * frame_bytes, frame_bytes), width, height, size,
              std::span(pixels_).subspan(static_cast<size_t>(i) * image_floats, image_floats));
        }));
    model_.encodeImages(std::span(pixels_).first(static_cast<size_t>(n) * image_floats), n,
                        std::span(features_).first(static_cast<size_t>(n) * dim));
    for (int32_t i = 0; i < n; ++i) {
      const auto slot = static_cast<size_t>(slots_[static_cast<size_t>(i0 + i)]);
      std::copy_n(features_.begin() + static_cast<std::ptrdiff_t>(i) * dim, dim,
                  out.begin() + static_cast<std::ptrdiff_t>(slot * static_cast<size_t>(dim)));
    }
  }
  return total;
}

}  // namespace cow
