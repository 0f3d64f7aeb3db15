// The CLIP localizers on the tiny reference model: Grad-CAM's map is the model's relevance
// upsampled as torch does it, k-Patch and k-Lang are softmaxes of the crop and prompt scores,
// the masks follow the thresholds, and a slot's answer does not depend on its batch or threads.
#include "systems/localize/clip.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <fstream>
#include <memory>
#include <numeric>
#include <vector>

#include "components/episode.hpp"
#include "components/goal.hpp"
#include "components/observation.hpp"
#include "components/saliency.hpp"
#include "engine/data_dir.hpp"
#include "engine/error.hpp"
#include "engine/threads.hpp"
#include "nn/image_preprocess.hpp"
#include "systems/clip_features.hpp"

namespace cow {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

const fs::path kFixtures = COW_CLIP_FIXTURES;

std::vector<float> readFloats(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  EXPECT_TRUE(in) << path;
  in.seekg(0, std::ios::end);
  std::vector<float> v(static_cast<size_t>(in.tellg()) / sizeof(float));
  in.seekg(0);
  in.read(reinterpret_cast<char*>(v.data()), static_cast<std::streamsize>(v.size() * 4));
  return v;
}

TEST(ClipGoalText, CategoryNamesBecomePhrases) {
  EXPECT_EQ(clipGoalText("chest_of_drawers"), "chest of drawers");
  EXPECT_EQ(clipGoalText("tv_monitor"), "tv monitor");
  EXPECT_EQ(clipGoalText("plant"), "plant");
  EXPECT_EQ(clipGoalText("AlarmClock"), "alarm clock");
  EXPECT_EQ(clipGoalText("GarbageCan"), "garbage can");
  EXPECT_EQ(clipGoalText("BasketBall"), "basketball");
  EXPECT_EQ(clipGoalText("a blue stuffed cow"), "blue stuffed cow");
  EXPECT_EQ(clipGoalText("The red mug"), "red mug");
  EXPECT_EQ(clipGoalText("apple on a table"), "apple on a table");
}

TEST(ClipMethods, NamesParseBothWays) {
  EXPECT_EQ(parseClipMethod("clip-gradcam", "x"), ClipMethod::kGradCam);
  EXPECT_EQ(parseClipMethod("patch", "x"), ClipMethod::kPatch);
  EXPECT_EQ(parseClipMethod("clip-lang", "x"), ClipMethod::kLang);
  EXPECT_STREQ(clipMethodName(ClipMethod::kPatch), "clip-patch");
  try {
    parseClipMethod("clip-bogus", "--localizer");
    FAIL();
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("--localizer: unknown CLIP localizer 'clip-bogus'"));
  }
  EXPECT_EQ(positionalPrompts().size(), 9u);
  EXPECT_EQ(positionalPrompts()[0], "a photo of a {} in the top left.");
}

TEST(ClipSettings, ThresholdsComeFromThePreset) {
  Config habitat = presetConfig("habitat-like"), robothor = presetConfig("robothor-like");
  habitat.localizer.method = robothor.localizer.method = "clip-gradcam";
  EXPECT_FLOAT_EQ(clipLocalizerSettings(habitat.localizer).threshold, 0.375f);
  EXPECT_FLOAT_EQ(clipLocalizerSettings(robothor.localizer).threshold, 0.625f);
  habitat.localizer.method = robothor.localizer.method = "clip-patch";
  EXPECT_FLOAT_EQ(clipLocalizerSettings(habitat.localizer).threshold, 0.91f);
  EXPECT_FLOAT_EQ(clipLocalizerSettings(robothor.localizer).threshold, 0.875f);
  habitat.localizer.method = "clip-lang";
  habitat.localizer.prompts = "vg";
  const ClipLocalizerSettings lang = clipLocalizerSettings(habitat.localizer);
  EXPECT_FLOAT_EQ(lang.threshold, 0.25f);
  EXPECT_EQ(lang.prompts, nn::PromptSet::kVideoGame);
}

// torch.nn.functional.interpolate(bilinear, align_corners=False) of random grids.
TEST(RelevanceToFrame, MatchesTorchBilinear) {
  for (auto [g, side] : {std::pair{4, 64}, std::pair{7, 224}}) {
    const std::vector<float> data =
        readFloats(kFixtures / ("localizer-upsample-" + std::to_string(g) + "to" +
                                std::to_string(side) + ".f32"));
    ASSERT_EQ(data.size(), static_cast<size_t>(g * g + side * side));
    std::vector<float> out(static_cast<size_t>(side * side));
    relevanceToFrame(std::span(data).first(static_cast<size_t>(g * g)), g, side, side, 1.0f, out);
    for (size_t i = 0; i < out.size(); ++i)
      ASSERT_NEAR(out[i], data[static_cast<size_t>(g * g) + i], 1e-6) << g << " " << i;
  }
}

// A 640 x 480 frame: CLIP sees its centre 480 x 480 square; the sides stay zero.
TEST(RelevanceToFrame, WideFramesMapTheCentreSquare) {
  const std::vector<float> data = readFloats(kFixtures / "localizer-upsample-7to480.f32");
  std::vector<float> out(640 * 480);
  relevanceToFrame(std::span(data).first(49), 7, 640, 480, 10.0f, out);
  for (int y = 0; y < 480; ++y)
    for (int x = 0; x < 640; ++x) {
      const float got = out[static_cast<size_t>(y * 640 + x)];
      if (x < 80 || x >= 560)
        ASSERT_EQ(got, 0.0f) << x << "," << y;
      else
        ASSERT_NEAR(got, 10.0f * data[49 + static_cast<size_t>(y * 480 + x - 80)], 1e-5);
    }
}

// Smooth colour fields with noise: different per seed, like nothing in particular.
std::vector<uint8_t> syntheticFrame(int32_t width, int32_t height, uint32_t seed) {
  std::vector<uint8_t> rgb(static_cast<size_t>(width * height * 3));
  uint32_t state = seed * 2654435761u + 1;
  for (int32_t y = 0; y < height; ++y)
    for (int32_t x = 0; x < width; ++x)
      for (int32_t c = 0; c < 3; ++c) {
        state = state * 1664525u + 1013904223u;
        const float wave = std::sin(0.11f * static_cast<float>(x * (c + 1) + seed) +
                                    0.07f * static_cast<float>(y * (3 - c)));
        const int v = static_cast<int>(128 + 90 * wave) + static_cast<int>(state >> 28) - 8;
        rgb[static_cast<size_t>((y * width + x) * 3 + c)] =
            static_cast<uint8_t>(std::clamp(v, 0, 255));
      }
  return rgb;
}

class ClipLocalizerTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    model_ = new nn::ClipModel(nn::loadClipWeights(kFixtures / "tiny-hf.safetensors"));
    tokenizer_ = new nn::ClipTokenizer(
        nn::ClipTokenizer::load(dataDir() / "clip" / "bpe_simple_vocab_16e6.txt.gz"));
    texts_ = new nn::TextFeatureCache(*model_, *tokenizer_);
  }
  static void TearDownTestSuite() {
    delete texts_;
    delete tokenizer_;
    delete model_;
  }
  static constexpr int32_t kWidth = 96, kHeight = 80;
  static inline nn::ClipModel* model_ = nullptr;
  static inline nn::ClipTokenizer* tokenizer_ = nullptr;
  static inline nn::TextFeatureCache* texts_ = nullptr;

  ClipLocalizer localizer(ClipMethod method, float threshold) {
    return ClipLocalizer(*model_, *texts_, {method, nn::PromptSet::kSimple, threshold});
  }
  // One frame, one goal: the raw map and its answer.
  std::vector<float> rawMap(ClipLocalizer& l, const std::vector<uint8_t>& rgb,
                            std::string_view goal, ClipAnswer& answer, bool masked = false) {
    std::vector<float> map(static_cast<size_t>(kWidth * kHeight));
    const ClipFrame frame{rgb, kWidth, kHeight};
    const ClipQuery query{0, goal};
    l.run({&frame, 1}, {&query, 1}, map, {&answer, 1}, masked);
    return map;
  }
  std::vector<float> imageFeatures(const std::vector<uint8_t>& rgb, const nn::PixelRect* region) {
    const int32_t s = model_->imageSize();
    std::vector<float> pixels(static_cast<size_t>(3 * s * s)), f(model_->embedDim());
    if (region != nullptr)
      nn::clipPreprocess(rgb, kWidth, kHeight, *region, s, pixels);
    else
      nn::clipPreprocess(rgb, kWidth, kHeight, s, pixels);
    model_->encodeImages(pixels, 1, f);
    return f;
  }
  static std::vector<float> softmax(std::vector<float> v) {
    const float top = *std::max_element(v.begin(), v.end());
    float sum = 0;
    for (float& x : v) sum += (x = std::exp(x - top));
    for (float& x : v) x /= sum;
    return v;
  }
  static float dot(std::span<const float> a, std::span<const float> b) {
    return std::inner_product(a.begin(), a.end(), b.begin(), 0.0f);
  }
};

TEST_F(ClipLocalizerTest, GradCamMapIsTheModelsRelevanceTimesTen) {
  const std::vector<uint8_t> rgb = syntheticFrame(kWidth, kHeight, 1);
  ClipLocalizer l = localizer(ClipMethod::kGradCam, 0.0f);
  ClipAnswer answer;
  const std::vector<float> map = rawMap(l, rgb, "plant", answer);

  const int32_t s = model_->imageSize(), g = model_->architecture().grid();
  std::vector<float> pixels(static_cast<size_t>(3 * s * s)), relevance(g * g), score(1),
      feature(model_->embedDim());
  nn::clipPreprocess(rgb, kWidth, kHeight, s, pixels);
  model_->gradCam(pixels, 1, texts_->feature(nn::PromptSet::kSimple, "plant"), relevance, score,
                  feature);
  std::vector<float> expected(map.size());
  relevanceToFrame(relevance, g, kWidth, kHeight, 10.0f, expected);
  ASSERT_EQ(map, expected);
  EXPECT_FLOAT_EQ(answer.confidence, *std::max_element(expected.begin(), expected.end()));
  EXPECT_GT(answer.confidence, 0.0f);
}

TEST_F(ClipLocalizerTest, GradCamMaskIsWhereTheMapExceedsTheThreshold) {
  const std::vector<uint8_t> rgb = syntheticFrame(kWidth, kHeight, 2);
  ClipAnswer raw_answer;
  ClipLocalizer probe = localizer(ClipMethod::kGradCam, 0.0f);
  const std::vector<float> raw = rawMap(probe, rgb, "sofa", raw_answer);
  const float peak = raw_answer.confidence;
  ASSERT_GT(peak, 0.0f);

  // Just below the peak: fires, and the mask is the pixels above the threshold.
  ClipLocalizer fires = localizer(ClipMethod::kGradCam, 0.8f * peak);
  ClipAnswer a;
  const std::vector<float> mask = rawMap(fires, rgb, "sofa", a, true);
  EXPECT_EQ(a.fired, 1);
  int64_t on = 0;
  for (size_t i = 0; i < raw.size(); ++i) {
    if (raw[i] > 0.8f * peak) {
      ++on;
      EXPECT_FLOAT_EQ(mask[i], std::min(raw[i], 1.0f));
    } else {
      EXPECT_EQ(mask[i], 0.0f);
    }
  }
  EXPECT_GT(on, 0);
  EXPECT_LT(on, static_cast<int64_t>(raw.size()));

  // Above the peak: nothing.
  ClipLocalizer silent = localizer(ClipMethod::kGradCam, 1.01f * peak);
  const std::vector<float> none = rawMap(silent, rgb, "sofa", a, true);
  EXPECT_EQ(a.fired, 0);
  EXPECT_TRUE(std::all_of(none.begin(), none.end(), [](float v) { return v == 0.0f; }));
}

TEST_F(ClipLocalizerTest, PatchIsTheSoftmaxOfTheNineCropScores) {
  const std::vector<uint8_t> rgb = syntheticFrame(kWidth, kHeight, 3);
  ClipLocalizer l = localizer(ClipMethod::kPatch, 0.0f);
  ClipAnswer answer;
  const std::vector<float> map = rawMap(l, rgb, "chair", answer);
  const std::span<const float> text = texts_->feature(nn::PromptSet::kSimple, "chair");
  std::vector<float> logits;
  std::vector<nn::PixelRect> crops;
  for (int k = 0; k < 9; ++k) {
    const int32_t r = k / 3, c = k % 3;
    crops.push_back({c * kWidth / 3, r * kHeight / 3, (c + 1) * kWidth / 3 - c * kWidth / 3,
                     (r + 1) * kHeight / 3 - r * kHeight / 3});
    logits.push_back(model_->logitScale() * dot(imageFeatures(rgb, &crops.back()), text));
  }
  const std::vector<float> p = softmax(logits);
  for (int k = 0; k < 9; ++k) {
    const nn::PixelRect& c = crops[static_cast<size_t>(k)];
    EXPECT_NEAR(map[static_cast<size_t>(c.y * kWidth + c.x)], p[static_cast<size_t>(k)], 1e-5);
    EXPECT_NEAR(map[static_cast<size_t>((c.y + c.height - 1) * kWidth + c.x + c.width - 1)],
                p[static_cast<size_t>(k)], 1e-5);
  }
  EXPECT_NEAR(answer.confidence, *std::max_element(p.begin(), p.end()), 1e-5);
  EXPECT_NEAR(std::accumulate(p.begin(), p.end(), 0.0f), 1.0f, 1e-5);
}

TEST_F(ClipLocalizerTest, LangIsTheSoftmaxOverPositionalPrompts) {
  const std::vector<uint8_t> rgb = syntheticFrame(kWidth, kHeight, 4);
  ClipLocalizer l = localizer(ClipMethod::kLang, 0.0f);
  ClipAnswer answer;
  const std::vector<float> map = rawMap(l, rgb, "bed", answer);
  const std::vector<float> image = imageFeatures(rgb, nullptr);
  std::vector<float> logits;
  for (const std::string& prompt : positionalPrompts())
    logits.push_back(model_->logitScale() *
                     dot(image, texts_->promptFeature(nn::fillTemplate(prompt, "bed"))));
  const std::vector<float> p = softmax(logits);
  // Top left ninth, centre ninth, bottom right ninth.
  EXPECT_NEAR(map[0], p[0], 1e-5);
  EXPECT_NEAR(map[static_cast<size_t>((kHeight / 2) * kWidth + kWidth / 2)], p[4], 1e-5);
  EXPECT_NEAR(map.back(), p[8], 1e-5);
  EXPECT_NEAR(answer.confidence, *std::max_element(p.begin(), p.end()), 1e-5);

  // Masked with a threshold under the best: only the best ninth is non-zero.
  ClipLocalizer fires = localizer(ClipMethod::kLang, 0.5f * answer.confidence);
  ClipAnswer a;
  const std::vector<float> mask = rawMap(fires, rgb, "bed", a, true);
  EXPECT_EQ(a.fired, 1);
  const int64_t on = std::count_if(mask.begin(), mask.end(), [](float v) { return v > 0; });
  EXPECT_NEAR(static_cast<double>(on), kWidth * kHeight / 9.0, kWidth + kHeight);
}

// The table path: a slot's saliency and fired flag are the same alone, in a batch with
// inactive slots between, and with 1 or 2 threads.
TEST_F(ClipLocalizerTest, SlotsDoNotDependOnTheirBatchOrThreads) {
  const std::vector<std::string> goals = {"plant", "chest_of_drawers", "AlarmClock"};
  const std::vector<std::string> goal_texts = goals;
  const std::vector<const Scene*> scenes = {nullptr};
  auto makeTable = [&](int32_t capacity) {
    auto table = std::make_unique<Table>(capacity);
    table->add(kActive);
    table->add(kSceneIndex);
    table->add(kGoalIndex);
    table->add(kRgb, {kHeight, kWidth, 3});
    addLocalizerColumns(kWidth, kHeight, *table);
    return table;
  };
  for (ClipMethod method : {ClipMethod::kGradCam, ClipMethod::kPatch, ClipMethod::kLang}) {
    ClipLocalizer l = localizer(method, method == ClipMethod::kGradCam ? 0.01f : 0.2f);
    // Five slots, slot 1 inactive.
    auto batch = makeTable(5);
    for (int32_t s = 0; s < 5; ++s) {
      batch->get(kActive)[static_cast<size_t>(s)] = s != 1;
      batch->get(kGoalIndex)[static_cast<size_t>(s)] = s % 3;
      const std::vector<uint8_t> rgb = syntheticFrame(kWidth, kHeight, 10 + s);
      std::copy(rgb.begin(), rgb.end(), batch->slot(kRgb, s).begin());
    }
    {
      const ThreadLimit two(2);
      l.localize({scenes, goal_texts}, *batch);
    }
    for (int32_t s : {0, 2, 4}) {
      auto alone = makeTable(1);
      alone->get(kActive)[0] = 1;
      alone->get(kGoalIndex)[0] = s % 3;
      const std::vector<uint8_t> rgb = syntheticFrame(kWidth, kHeight, 10 + s);
      std::copy(rgb.begin(), rgb.end(), alone->slot(kRgb, 0).begin());
      const ThreadLimit one(1);
      l.localize({scenes, goal_texts}, *alone);
      const std::span<const float> a = alone->slot(kSaliency, 0), b = batch->slot(kSaliency, s);
      EXPECT_EQ(std::memcmp(a.data(), b.data(), a.size_bytes()), 0)
          << clipMethodName(method) << " slot " << s;
      EXPECT_EQ(alone->get(kLocalizerFired)[0],
                batch->get(kLocalizerFired)[static_cast<size_t>(s)]);
    }
  }
}

TEST_F(ClipLocalizerTest, GradCamAndLangShareTheirPassWithTheExplorersFeatures) {
  // A clip-backbone explorer's kClipFeatures: Grad-CAM and k-Lang write them from their own
  // pass, equal to ClipFeatureSystem's; k-Patch (nine crops) writes none, and the pipeline runs
  // the feature system instead.
  const std::vector<std::string> goal_texts = {"plant", "Television"};
  const std::vector<const Scene*> scenes = {nullptr};
  ClipFeatureSystem reference(*model_);
  for (ClipMethod method : {ClipMethod::kGradCam, ClipMethod::kPatch, ClipMethod::kLang}) {
    SCOPED_TRACE(clipMethodName(method));
    ClipLocalizer l = localizer(method, 0.2f);
    EXPECT_EQ(l.writesClipFeatures(), method != ClipMethod::kPatch);
    Table table(4);
    table.add(kActive);
    table.add(kSceneIndex);
    table.add(kGoalIndex);
    table.add(kRgb, {kHeight, kWidth, 3});
    addLocalizerColumns(kWidth, kHeight, table);
    reference.addColumns(table);
    std::vector<int32_t> drawn(4, 0);
    for (int32_t s = 0; s < 4; ++s) {
      const bool active = s != 2;
      table.get(kActive)[static_cast<size_t>(s)] = active;
      drawn[static_cast<size_t>(s)] = active;
      table.get(kGoalIndex)[static_cast<size_t>(s)] = s % 2;
      const std::vector<uint8_t> rgb = syntheticFrame(kWidth, kHeight, 30 + s);
      std::copy(rgb.begin(), rgb.end(), table.slot(kRgb, s).begin());
    }
    const float kUnwritten = -7.0f;
    std::fill(table.get(kClipFeatures).begin(), table.get(kClipFeatures).end(), kUnwritten);
    l.localize({scenes, goal_texts}, table);
    const std::vector<float> written(table.get(kClipFeatures).begin(),
                                     table.get(kClipFeatures).end());
    reference.run(kWidth, kHeight, drawn, table);
    for (int32_t s = 0; s < 4; ++s) {
      const std::span<const float> want = table.slot(kClipFeatures, s);
      const auto begin = written.begin() + static_cast<ptrdiff_t>(s * want.size());
      double norm = 0;
      for (size_t k = 0; k < want.size(); ++k) {
        const float got = begin[static_cast<ptrdiff_t>(k)];
        if (method == ClipMethod::kPatch || s == 2) {
          ASSERT_EQ(got, kUnwritten) << "slot " << s;
        } else {
          ASSERT_NEAR(got, want[k], 1e-5f) << "slot " << s << " feature " << k;
          norm += static_cast<double>(got) * got;
        }
      }
      if (method != ClipMethod::kPatch && s != 2) {
        EXPECT_NEAR(norm, 1.0, 1e-4) << s;
      }
    }
  }
}

}  // namespace
}  // namespace cow
