#include "nn/prompts.hpp"

#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>

#include "engine/data_dir.hpp"
#include "engine/error.hpp"

namespace cow::nn {

std::vector<std::string> loadPromptTemplates(const std::filesystem::path& path) {
  const std::string where = path.string();
  std::ifstream in(path);
  if (!in) throw Error(where, "cannot open the prompt templates");
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(in);
  } catch (const nlohmann::json::exception& e) {
    throw Error(where, std::string("malformed JSON: ") + e.what());
  }
  if (!j.is_array() || j.empty()) throw Error(where, "expected a non-empty array of strings");
  std::vector<std::string> templates;
  for (size_t i = 0; i < j.size(); ++i) {
    if (!j[i].is_string()) throw Error(where, "item " + std::to_string(i) + ": expected a string");
    std::string t = j[i].get<std::string>();
    const size_t first = t.find("{}");
    if (first == std::string::npos || t.find("{}", first + 2) != std::string::npos) {
      throw Error(where,
                  "item " + std::to_string(i) + ": expected exactly one \"{}\" in '" + t + "'");
    }
    templates.push_back(std::move(t));
  }
  return templates;
}

namespace {

// Mean of n L2-normalized rows, re-normalized.
std::vector<float> meanNormalized(std::span<const float> rows, int64_t n, int64_t dim) {
  std::vector<double> sum(static_cast<size_t>(dim), 0.0);
  for (int64_t i = 0; i < n; ++i) {
    for (int64_t d = 0; d < dim; ++d) sum[d] += rows[i * dim + d];
  }
  double norm = 0.0;
  for (const double v : sum) norm += v * v;
  norm = std::sqrt(norm);
  std::vector<float> out(static_cast<size_t>(dim));
  for (int64_t d = 0; d < dim; ++d) out[d] = static_cast<float>(norm > 0.0 ? sum[d] / norm : 0.0);
  return out;
}

}  // namespace

PromptSet parsePromptSet(std::string_view name) {
  if (name == "openai") return PromptSet::kOpenAi;
  if (name == "vg") return PromptSet::kVideoGame;
  if (name == "simple") return PromptSet::kSimple;
  throw Error("--prompts",
              "unknown prompt set '" + std::string(name) + "' (expected openai, vg or simple)");
}

const char* promptSetName(PromptSet set) {
  switch (set) {
    case PromptSet::kOpenAi:
      return "openai";
    case PromptSet::kVideoGame:
      return "vg";
    case PromptSet::kSimple:
      return "simple";
  }
  return "?";
}

const std::vector<std::string>& promptTemplates(PromptSet set) {
  static const std::vector<std::string> video_game = {"a photo of a {} in a video game."};
  static const std::vector<std::string> simple = {"a photo of a {}."};
  switch (set) {
    case PromptSet::kOpenAi: {
      // Read on first use; a failed read throws again on the next call.
      static const std::vector<std::string> openai =
          loadPromptTemplates(dataDir() / "clip/openai_imagenet_templates.json");
      return openai;
    }
    case PromptSet::kVideoGame:
      return video_game;
    case PromptSet::kSimple:
      return simple;
  }
  return simple;
}

std::string fillTemplate(std::string_view template_text, std::string_view text) {
  std::string out(template_text);
  const size_t at = out.find("{}");
  if (at != std::string::npos) out.replace(at, 2, text);
  return out;
}

TextFeatureCache::TextFeatureCache(ClipModel& model, const ClipTokenizer& tokenizer)
    : model_(model), tokenizer_(tokenizer) {}

std::span<const float> TextFeatureCache::feature(PromptSet set, std::string_view text) {
  const auto key = std::make_pair(static_cast<int32_t>(set), std::string(text));
  if (const auto it = cache_.find(key); it != cache_.end()) return it->second;
  const std::vector<std::string>& templates = promptTemplates(set);
  const int32_t context = model_.architecture().context_length;
  const int64_t n = static_cast<int64_t>(templates.size());
  std::vector<int32_t> tokens;
  tokens.reserve(static_cast<size_t>(n * context));
  for (const std::string& t : templates) {
    const std::vector<int32_t> ids = tokenizer_.tokenize(fillTemplate(t, text), context);
    tokens.insert(tokens.end(), ids.begin(), ids.end());
  }
  const int64_t dim = model_.embedDim();
  std::vector<float> features(static_cast<size_t>(n * dim));
  model_.encodeText(tokens, n, features);
  return cache_.emplace(key, meanNormalized(features, n, dim)).first->second;
}

std::span<const float> TextFeatureCache::promptFeature(std::string_view prompt) {
  // Key -1: no template set.
  const auto key = std::make_pair(int32_t{-1}, std::string(prompt));
  if (const auto it = cache_.find(key); it != cache_.end()) return it->second;
  const int32_t context = model_.architecture().context_length;
  const std::vector<int32_t> tokens = tokenizer_.tokenize(prompt, context);
  std::vector<float> feature(static_cast<size_t>(model_.embedDim()));
  model_.encodeText(tokens, 1, feature);
  return cache_.emplace(key, std::move(feature)).first->second;
}

}  // namespace cow::nn
