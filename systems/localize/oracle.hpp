// The oracle localizer: saliency 1 on the pixels of instances of the goal category (from the
// instance image and the scene's ground truth), 0 elsewhere; it fires when the goal covers at
// least min_fraction of the image. The upper bound of localization.
#pragma once

#include <tbb/enumerable_thread_specific.h>

#include <cstdint>
#include <vector>

#include "systems/localize/localizer.hpp"

namespace cow {

class OracleLocalizer final : public Localizer {
 public:
  // CoW's box rule for small objects is 0.09% of the image; the same floor keeps one-pixel
  // glimpses from firing.
  explicit OracleLocalizer(float min_fraction = 0.0009f) : min_fraction_(min_fraction) {}
  const char* name() const override { return "oracle"; }
  float minFraction() const { return min_fraction_; }
  void localize(const LocalizeInputs& inputs, Table& table) override;
  bool readsRgb() const override { return false; }  // instance masks only

 private:
  float min_fraction_;
  // Per thread: whether each instance id (index = id, 0 = nothing hit) of the slot's scene is
  // its goal, so the pixel loop compares no strings. Grows to the largest scene once.
  tbb::enumerable_thread_specific<std::vector<uint8_t>> is_goal_scratch_;
};

}  // namespace cow
