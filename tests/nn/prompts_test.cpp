#include "nn/prompts.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "engine/data_dir.hpp"
#include "engine/error.hpp"
#include "nn/clip_weights.hpp"

namespace cow::nn {
namespace {

TEST(PromptSets, ParseAndName) {
  EXPECT_EQ(parsePromptSet("openai"), PromptSet::kOpenAi);
  EXPECT_EQ(parsePromptSet("vg"), PromptSet::kVideoGame);
  EXPECT_EQ(parsePromptSet("simple"), PromptSet::kSimple);
  for (const PromptSet set : {PromptSet::kOpenAi, PromptSet::kVideoGame, PromptSet::kSimple}) {
    EXPECT_EQ(parsePromptSet(promptSetName(set)), set);
  }
  try {
    parsePromptSet("x");
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_EQ(e.where(), "--prompts");
    EXPECT_STREQ(e.what(), "--prompts: unknown prompt set 'x' (expected openai, vg or simple)");
  }
  EXPECT_THROW(parsePromptSet(""), Error);
  EXPECT_THROW(parsePromptSet("OpenAI"), Error);
}

TEST(PromptTemplates, Sets) {
  const std::vector<std::string>& openai = promptTemplates(PromptSet::kOpenAi);
  ASSERT_EQ(openai.size(), 80u);
  EXPECT_EQ(openai.front(), "a bad photo of a {}.");
  EXPECT_EQ(openai.back(), "a tattoo of the {}.");
  for (const std::string& t : openai) {
    const size_t at = t.find("{}");
    ASSERT_NE(at, std::string::npos) << t;
    EXPECT_EQ(t.find("{}", at + 2), std::string::npos) << t;
  }
  EXPECT_EQ(promptTemplates(PromptSet::kVideoGame),
            (std::vector<std::string>{"a photo of a {} in a video game."}));
  EXPECT_EQ(promptTemplates(PromptSet::kSimple), (std::vector<std::string>{"a photo of a {}."}));
}

TEST(PromptTemplates, Fill) {
  EXPECT_EQ(fillTemplate("a photo of a {}.", "potted plant"), "a photo of a potted plant.");
  EXPECT_EQ(fillTemplate("{}", "a blue stuffed cow"), "a blue stuffed cow");
  EXPECT_EQ(fillTemplate("the {} in a video game.", ""), "the  in a video game.");
  EXPECT_EQ(fillTemplate("no slot", "cat"), "no slot");
  EXPECT_EQ(fillTemplate("a {} of {}", "cat"), "a cat of {}");  // only the first
}

class PromptFiles : public ::testing::Test {
 protected:
  std::filesystem::path dir_ =
      std::filesystem::temp_directory_path() / ("cow_prompts_test_" + std::to_string(::getpid()));
  void SetUp() override { std::filesystem::create_directories(dir_); }
  void TearDown() override { std::filesystem::remove_all(dir_); }

  void expectError(const std::string& content, const std::string& message_part) {
    const std::filesystem::path path = dir_ / "templates.json";
    std::ofstream(path) << content;
    try {
      loadPromptTemplates(path);
      FAIL() << "no error for " << content;
    } catch (const Error& e) {
      EXPECT_EQ(e.where(), path.string());
      EXPECT_NE(std::string(e.what()).find(message_part), std::string::npos) << e.what();
    }
  }
};

TEST_F(PromptFiles, LoadsAndValidates) {
  const std::filesystem::path path = dir_ / "good.json";
  std::ofstream(path) << R"(["a {}.", "the {} in a game."])";
  EXPECT_EQ(loadPromptTemplates(path), (std::vector<std::string>{"a {}.", "the {} in a game."}));
  EXPECT_EQ(loadPromptTemplates(dataDir() / "clip/openai_imagenet_templates.json"),
            promptTemplates(PromptSet::kOpenAi));

  expectError(R"(["a {}.", "no slot"])", "item 1");
  expectError(R"(["{} and {}"])", "exactly one");
  expectError(R"(["a {}.", 3])", "expected a string");
  expectError(R"({"a": "{}"})", "array");
  expectError(R"([])", "array");
  expectError(R"(["a {}.")", "malformed JSON");
  try {
    loadPromptTemplates(dir_ / "absent.json");
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_EQ(e.where(), (dir_ / "absent.json").string());
  }
}

// With the tiny test model (tests/data/clip/tiny-hf.safetensors).
class PromptFeatures : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    weights_ = new ClipWeights(
        loadClipWeights(std::filesystem::path(COW_CLIP_FIXTURES) / "tiny-hf.safetensors"));
    tokenizer_ =
        new ClipTokenizer(ClipTokenizer::load(dataDir() / "clip/bpe_simple_vocab_16e6.txt.gz"));
  }
  static void TearDownTestSuite() {
    delete tokenizer_;
    delete weights_;
  }

  static std::vector<float> encode(ClipModel& model, const std::string& text) {
    const std::vector<int32_t> tokens =
        tokenizer_->tokenize(text, model.architecture().context_length);
    std::vector<float> feature(static_cast<size_t>(model.embedDim()));
    model.encodeText(tokens, 1, feature);
    return feature;
  }

  static ClipWeights* weights_;
  static ClipTokenizer* tokenizer_;
};
ClipWeights* PromptFeatures::weights_ = nullptr;
ClipTokenizer* PromptFeatures::tokenizer_ = nullptr;

void expectNear(std::span<const float> a, const std::vector<float>& b, float tolerance) {
  ASSERT_EQ(a.size(), b.size());
  for (size_t i = 0; i < b.size(); ++i) EXPECT_NEAR(a[i], b[i], tolerance) << i;
}

TEST_F(PromptFeatures, SimpleIsTheOnePrompt) {
  ClipModel model(*weights_);
  TextFeatureCache cache(model, *tokenizer_);
  const std::span<const float> f = cache.feature(PromptSet::kSimple, "plant");
  expectNear(f, encode(model, "a photo of a plant."), 1e-6f);
  double norm = 0;
  for (const float v : f) norm += static_cast<double>(v) * v;
  EXPECT_NEAR(norm, 1.0, 1e-6);
  expectNear(cache.promptFeature("a photo of a plant."), encode(model, "a photo of a plant."),
             0.0f);
}

TEST_F(PromptFeatures, OpenAiIsTheRenormalizedMean) {
  ClipModel model(*weights_);
  TextFeatureCache cache(model, *tokenizer_);
  const std::span<const float> f = cache.feature(PromptSet::kOpenAi, "potted plant");
  std::vector<double> sum(static_cast<size_t>(model.embedDim()), 0.0);
  for (const std::string& t : promptTemplates(PromptSet::kOpenAi)) {
    const std::vector<float> one = encode(model, fillTemplate(t, "potted plant"));
    for (size_t i = 0; i < sum.size(); ++i) sum[i] += one[i];
  }
  double norm = 0;
  for (const double v : sum) norm += v * v;
  std::vector<float> expected(sum.size());
  for (size_t i = 0; i < sum.size(); ++i)
    expected[i] = static_cast<float>(sum[i] / std::sqrt(norm));
  expectNear(f, expected, 1e-6f);
}

TEST_F(PromptFeatures, Cached) {
  ClipModel model(*weights_);
  TextFeatureCache cache(model, *tokenizer_);
  const std::span<const float> a = cache.feature(PromptSet::kVideoGame, "a blue stuffed cow");
  const std::vector<float> copy(a.begin(), a.end());
  const std::span<const float> b = cache.feature(PromptSet::kVideoGame, "a blue stuffed cow");
  EXPECT_EQ(a.data(), b.data());  // the same stored vector, not recomputed
  EXPECT_EQ(std::vector<float>(b.begin(), b.end()), copy);
  // Other sets and texts are other entries; earlier spans stay valid (std::map nodes).
  const std::span<const float> c = cache.feature(PromptSet::kSimple, "a blue stuffed cow");
  EXPECT_NE(c.data(), a.data());
  cache.feature(PromptSet::kOpenAi, "chair");
  EXPECT_EQ(std::vector<float>(a.begin(), a.end()), copy);
  const std::span<const float> p = cache.promptFeature("a blue stuffed cow");
  EXPECT_EQ(cache.promptFeature("a blue stuffed cow").data(), p.data());
}

}  // namespace
}  // namespace cow::nn
