// Loading CLIP for the commands that use it (cow clip, cow eval --localizer clip-*,
// cow localize-bench): the weights file, the tokenizer with the shipped vocabulary, the text
// feature cache, and the localizer built on them.
#pragma once

#include <filesystem>
#include <memory>
#include <string>

#include "engine/config.hpp"
#include "nn/clip_model.hpp"
#include "nn/prompts.hpp"
#include "nn/tokenizer.hpp"
#include "systems/localize/clip.hpp"
#include "systems/localize/localizer.hpp"

namespace cow {

// Where tools/get-clip-weights puts openai/clip-vit-base-patch32: <cow cache>/clip/.
std::filesystem::path defaultClipWeights();

// The weights a command uses: `path`, or the default when empty. cow::Error("--clip-weights",...)
// saying how to get them when the file is not there.
std::filesystem::path resolveClipWeights(const std::string& path);

// A loaded model with its tokenizer and text-feature cache (which refer to each other, so the
// stack is never moved).
struct ClipStack {
  ClipStack(const nn::ClipWeights& weights, nn::ClipModelOptions options);
  nn::ClipModel model;
  nn::ClipTokenizer tokenizer;
  nn::TextFeatureCache texts;
};
// Loads config.weights (resolved as above) in config.precision; logs what was loaded.
std::unique_ptr<ClipStack> loadClip(const LocalizerConfig& config);

// A command's --localizer and CLIP options into config.localizer; unknown names are cow::Error
// naming the option.
void chooseLocalizer(const std::string& method, const LocalizerConfig& clip_options,
                     LocalizerConfig& config);

// The localizer a config names: the oracle (firing from `oracle_min_fraction` of the frame), or a
// CLIP method with its model loaded (and config.weights set to the file used).
struct LoadedLocalizer {
  std::unique_ptr<ClipStack> clip;
  std::unique_ptr<Localizer> localizer;
  ClipLocalizer* clip_localizer = nullptr;  // the same object, when it is a CLIP one
};
LoadedLocalizer loadLocalizer(LocalizerConfig& config, float oracle_min_fraction);

// The model a run's CLIP image features (kClipFeatures) come from: the CLIP localizer's, or with
// the oracle config.weights (the cache's default when empty), loaded into `owned`.
nn::ClipModel& featureModel(const LoadedLocalizer& loaded, const LocalizerConfig& config,
                            std::unique_ptr<ClipStack>& owned);

}  // namespace cow
