// The localizer interface: given each slot's goal text and its current frame, per-pixel saliency
// in [0, 1] (kSaliency) and whether the goal is believed to be in view (kLocalizerFired). One
// virtual call per batch, never per slot or pixel; implementations gather the active slots, run
// once and scatter. Oracle (ground-truth masks) here; the CLIP localizers plug in the same way.
#pragma once

#include <span>
#include <string>
#include <vector>

#include "engine/table.hpp"
#include "scenes/scene.hpp"

namespace cow {

struct LocalizeInputs {
  std::span<const Scene* const> scenes;  // indexed by kSceneIndex
  std::span<const std::string> goals;    // indexed by kGoalIndex
};

class Localizer {
 public:
  virtual ~Localizer() = default;
  virtual const char* name() const = 0;
  // Reads kActive, kSceneIndex, kGoalIndex and the observation columns it needs; writes kSaliency
  // and kLocalizerFired of every active slot.
  virtual void localize(const LocalizeInputs& inputs, Table& table) = 0;
  // True when localize() also writes kClipFeatures (systems/clip_features.hpp) of every active
  // slot, from its own pass over the frame, whenever the table has that column: a clip-backbone
  // explorer then needs no second ViT pass.
  virtual bool writesClipFeatures() const { return false; }
  // False when localize() never reads the RGB frame (kRgb): a run with no other reader of it
  // then renders none.
  virtual bool readsRgb() const { return true; }
};

// Adds kSaliency [height, width] and kLocalizerFired.
void addLocalizerColumns(int32_t width, int32_t height, Table& table);

}  // namespace cow
