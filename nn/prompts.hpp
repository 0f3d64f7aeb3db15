// Prompt ensembles and the text-feature cache. A goal's text feature is the mean of its
// L2-normalized template features, re-normalized (CLIP's zero-shot recipe); any free text
// works as a goal ("a blue stuffed cow"), not only benchmark categories.
#pragma once

#include <cstdint>
#include <filesystem>
#include <map>
#include <span>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "nn/clip_model.hpp"
#include "nn/tokenizer.hpp"

namespace cow::nn {

// openai: the 80 ImageNet templates (data/clip/openai_imagenet_templates.json);
// vg: "a photo of a {} in a video game."; simple: "a photo of a {}.".
enum class PromptSet : int32_t { kOpenAi, kVideoGame, kSimple };
// Throws cow::Error("--prompts", ...) naming the accepted values.
PromptSet parsePromptSet(std::string_view name);
const char* promptSetName(PromptSet set);  // "openai" / "vg" / "simple"

// Templates with one "{}" each. openai's are read from data_dir/clip/openai_imagenet_templates.json
// once (throws cow::Error naming the file when it is missing or malformed).
const std::vector<std::string>& promptTemplates(PromptSet set);
// Reads a JSON array of templates, each with exactly one "{}" (throws cow::Error naming the file).
std::vector<std::string> loadPromptTemplates(const std::filesystem::path& path);
std::string fillTemplate(std::string_view template_text, std::string_view text);

// Text features cached per (prompt set, text) for one model. Not thread-safe.
class TextFeatureCache {
 public:
  TextFeatureCache(ClipModel& model, const ClipTokenizer& tokenizer);
  // The ensembled feature of `text` ([embed_dim], L2-normalized); computed once.
  std::span<const float> feature(PromptSet set, std::string_view text);
  // One prompt as written, no template (k-Lang's positional prompts); computed once.
  std::span<const float> promptFeature(std::string_view prompt);

 private:
  ClipModel& model_;
  const ClipTokenizer& tokenizer_;
  std::map<std::pair<int32_t, std::string>, std::vector<float>> cache_;
};

}  // namespace cow::nn
