#include <gtest/gtest.h>

#include "nn/clip_weights.hpp"

#include <gmock/gmock.h>

#include <cmath>
#include <fstream>
#include <functional>
#include <iterator>

#include "engine/error.hpp"
#include "tests/support/test_support.hpp"

namespace cow::nn {
namespace {

namespace fs = std::filesystem;
using cow::testing::errorOf;
using ::testing::HasSubstr;

fs::path fixture(const std::string& name) { return fs::path(COW_CLIP_FIXTURES) / name; }

// Every weight vector of the canonical form, named, in a fixed order.
std::vector<std::pair<std::string, const std::vector<float>*>> allVectors(const ClipWeights& w) {
  std::vector<std::pair<std::string, const std::vector<float>*>> out;
  const auto norm = [&](const std::string& n, const LayerNormWeights& l) {
    out.push_back({n + ".weight", &l.weight});
    out.push_back({n + ".bias", &l.bias});
  };
  const auto linear = [&](const std::string& n, const LinearWeights& l) {
    out.push_back({n + ".weight", &l.weight});
    out.push_back({n + ".bias", &l.bias});
  };
  const auto blocks = [&](const std::string& n, const std::vector<BlockWeights>& bs) {
    for (size_t i = 0; i < bs.size(); ++i) {
      const std::string p = n + std::to_string(i);
      norm(p + ".ln1", bs[i].ln1);
      linear(p + ".qkv", bs[i].qkv);
      linear(p + ".out", bs[i].out);
      norm(p + ".ln2", bs[i].ln2);
      linear(p + ".fc1", bs[i].fc1);
      linear(p + ".fc2", bs[i].fc2);
    }
  };
  out.push_back({"vision.patch_embedding", &w.vision.patch_embedding});
  out.push_back({"vision.class_embedding", &w.vision.class_embedding});
  out.push_back({"vision.positional_embedding", &w.vision.positional_embedding});
  norm("vision.ln_pre", w.vision.ln_pre);
  blocks("vision.", w.vision.blocks);
  norm("vision.ln_post", w.vision.ln_post);
  linear("vision.projection", w.vision.projection);
  out.push_back({"text.token_embedding", &w.text.token_embedding});
  out.push_back({"text.positional_embedding", &w.text.positional_embedding});
  blocks("text.", w.text.blocks);
  norm("text.ln_final", w.text.ln_final);
  linear("text.projection", w.text.projection);
  return out;
}

// Expects b == round(a) for every weight, `round` being the storage rounding.
void expectRounded(const ClipWeights& a, const ClipWeights& b,
                   const std::function<float(float)>& round) {
  const auto va = allVectors(a), vb = allVectors(b);
  ASSERT_EQ(va.size(), vb.size());
  for (size_t i = 0; i < va.size(); ++i) {
    const auto& x = *va[i].second;
    const auto& y = *vb[i].second;
    ASSERT_EQ(x.size(), y.size()) << va[i].first;
    size_t wrong = 0;
    for (size_t j = 0; j < x.size(); ++j) wrong += round(x[j]) != y[j];
    EXPECT_EQ(wrong, 0u) << va[i].first;
  }
  EXPECT_EQ(round(a.logit_scale_log), b.logit_scale_log);
}

void expectArchitecture(const ClipArchitecture& got, const ClipArchitecture& want) {
  EXPECT_EQ(got.vision_width, want.vision_width);
  EXPECT_EQ(got.vision_layers, want.vision_layers);
  EXPECT_EQ(got.vision_heads, want.vision_heads);
  EXPECT_EQ(got.patch_size, want.patch_size);
  EXPECT_EQ(got.image_size, want.image_size);
  EXPECT_EQ(got.text_width, want.text_width);
  EXPECT_EQ(got.text_layers, want.text_layers);
  EXPECT_EQ(got.text_heads, want.text_heads);
  EXPECT_EQ(got.context_length, want.context_length);
  EXPECT_EQ(got.vocab_size, want.vocab_size);
  EXPECT_EQ(got.embed_dim, want.embed_dim);
}

ClipArchitecture tinyArchitecture() {
  ClipArchitecture a;
  a.vision_width = 128;
  a.vision_layers = 2;
  a.vision_heads = 2;
  a.patch_size = 16;
  a.image_size = 64;
  a.text_width = 64;
  a.text_layers = 2;
  a.text_heads = 1;
  a.embed_dim = 64;
  return a;
}

// A small model for the error tests: the tiny widths with a short vocabulary.
ClipArchitecture smallArchitecture() {
  ClipArchitecture a = tinyArchitecture();
  a.vocab_size = 500;
  return a;
}

// Copies a float-only file through `edit`, which may change or drop (return false) tensors.
void rewrite(const fs::path& from, const fs::path& to,
             const std::function<bool(TensorToWrite&)>& edit) {
  const SafetensorsFile file = SafetensorsFile::open(from);
  std::vector<std::vector<float>> storage;
  storage.reserve(file.tensors().size());
  std::vector<TensorToWrite> tensors;
  for (const auto& t : file.tensors()) {
    auto& values = storage.emplace_back(t.elements());
    file.readF32(t, values);
    TensorToWrite w{t.name, t.dtype, t.shape, values};
    if (edit(w)) tensors.push_back(w);
  }
  writeSafetensors(to, tensors);
}

TEST(ClipWeightsTest, TinyHuggingFaceFixtureLoads) {
  const ClipWeights w = loadClipWeights(fixture("tiny-hf.safetensors"));
  EXPECT_EQ(w.layout, ClipLayout::kHuggingFace);
  EXPECT_STREQ(layoutName(w.layout), "huggingface");
  expectArchitecture(w.architecture, tinyArchitecture());
  EXPECT_EQ(w.architecture.grid(), 4);
  EXPECT_EQ(w.architecture.visionTokens(), 17);
  EXPECT_EQ(w.architecture.describe(), "ViT-W128/16 64 px (vision 128 x 2, text 64 x 2, embed 64)");
  EXPECT_NEAR(w.logit_scale_log, std::log(100.0f), 1e-6);
  EXPECT_EQ(w.source, fixture("tiny-hf.safetensors").string());
  EXPECT_EQ(w.vision.blocks.size(), 2u);
  EXPECT_EQ(w.text.blocks.size(), 2u);
  EXPECT_EQ(w.vision.blocks[0].qkv.out, 384);
  EXPECT_EQ(w.vision.blocks[0].qkv.in, 128);
  EXPECT_EQ(w.vision.blocks[0].qkv.weight.size(), 384u * 128);
  EXPECT_EQ(w.vision.blocks[1].fc1.out, 512);
  EXPECT_EQ(w.vision.blocks[1].fc2.in, 512);
  EXPECT_EQ(w.vision.projection.out, 64);
  EXPECT_EQ(w.vision.projection.in, 128);
  EXPECT_TRUE(w.vision.projection.bias.empty());
  EXPECT_EQ(w.text.token_embedding.size(), 49408u * 64);
}

TEST(ClipWeightsTest, TinyOpenClipFixtureLoads) {
  const ClipWeights w = loadClipWeights(fixture("tiny-openclip.safetensors"));
  EXPECT_EQ(w.layout, ClipLayout::kOpenClip);
  EXPECT_STREQ(layoutName(w.layout), "openclip");
  expectArchitecture(w.architecture, tinyArchitecture());
  EXPECT_NEAR(w.logit_scale_log, std::log(100.0f), 1e-6);
  EXPECT_TRUE(w.text.projection.bias.empty());
  EXPECT_EQ(w.text.projection.out, 64);
  EXPECT_EQ(w.text.projection.in, 64);
}

TEST(ClipWeightsTest, HalfAndBfloat16FixturesEqualTheRoundedWeights) {
  const ClipWeights hf = loadClipWeights(fixture("tiny-hf.safetensors"));
  const ClipWeights hf16 = loadClipWeights(fixture("tiny-hf-f16.safetensors"));
  expectArchitecture(hf16.architecture, hf.architecture);
  // torch rounds to nearest even, as our conversions do: the values agree exactly.
  expectRounded(hf, hf16, [](float v) { return halfToFloat(floatToHalf(v)); });

  const ClipWeights oc = loadClipWeights(fixture("tiny-openclip.safetensors"));
  const ClipWeights oc16 = loadClipWeights(fixture("tiny-openclip-bf16.safetensors"));
  expectArchitecture(oc16.architecture, oc.architecture);
  expectRounded(oc, oc16, [](float v) { return bfloat16ToFloat(floatToBfloat16(v)); });
}

TEST(ClipWeightsTest, OpenClipTensorsMapToTheCanonicalForm) {
  const fs::path path = fixture("tiny-openclip.safetensors");
  const ClipWeights w = loadClipWeights(path);
  const SafetensorsFile file = SafetensorsFile::open(path);
  const auto raw = [&](const std::string& name) {
    const StoredTensor* t = file.find(name);
    EXPECT_NE(t, nullptr) << name;
    std::vector<float> v(t ? t->elements() : 0);
    if (t) file.readF32(*t, v);
    return v;
  };
  // visual.proj is [width, embed] (x @ proj); canonical is [embed, width].
  const std::vector<float> proj = raw("visual.proj");
  for (int r = 0; r < 128; ++r) {
    for (int c = 0; c < 64; ++c) {
      ASSERT_EQ(w.vision.projection.weight[c * 128 + r], proj[r * 64 + c]) << r << " " << c;
    }
  }
  const std::vector<float> text_proj = raw("text_projection");
  for (int r = 0; r < 64; ++r) {
    for (int c = 0; c < 64; ++c)
      ASSERT_EQ(w.text.projection.weight[c * 64 + r], text_proj[r * 64 + c]);
  }
  EXPECT_EQ(w.vision.blocks[1].qkv.weight,
            raw("visual.transformer.resblocks.1.attn.in_proj_weight"));
  EXPECT_EQ(w.vision.blocks[1].qkv.bias, raw("visual.transformer.resblocks.1.attn.in_proj_bias"));
  EXPECT_EQ(w.text.blocks[0].out.weight, raw("transformer.resblocks.0.attn.out_proj.weight"));
  EXPECT_EQ(w.text.blocks[0].fc1.weight, raw("transformer.resblocks.0.mlp.c_fc.weight"));
  EXPECT_EQ(w.text.blocks[0].fc2.bias, raw("transformer.resblocks.0.mlp.c_proj.bias"));
  EXPECT_EQ(w.text.blocks[1].ln2.weight, raw("transformer.resblocks.1.ln_2.weight"));
  EXPECT_EQ(w.vision.ln_pre.bias, raw("visual.ln_pre.bias"));
  EXPECT_EQ(w.vision.class_embedding, raw("visual.class_embedding"));
  EXPECT_EQ(w.vision.positional_embedding, raw("visual.positional_embedding"));
  EXPECT_EQ(w.vision.patch_embedding, raw("visual.conv1.weight"));
  EXPECT_EQ(w.text.token_embedding, raw("token_embedding.weight"));
  EXPECT_EQ(w.text.positional_embedding, raw("positional_embedding"));
  EXPECT_EQ(w.text.ln_final.weight, raw("ln_final.weight"));
  // The fixture keeps the unused token rows zero (to compress) and the end token random.
  EXPECT_EQ(w.text.token_embedding[5000 * 64], 0.0f);
  EXPECT_NE(w.text.token_embedding[49407 * 64], 0.0f);
}

TEST(ClipWeightsTest, HuggingFaceQueryKeyValueAreConcatenated) {
  const fs::path path = fixture("tiny-hf.safetensors");
  const ClipWeights w = loadClipWeights(path);
  const SafetensorsFile file = SafetensorsFile::open(path);
  const auto raw = [&](const std::string& name) {
    const StoredTensor* t = file.find(name);
    EXPECT_NE(t, nullptr) << name;
    std::vector<float> v(t ? t->elements() : 0);
    if (t) file.readF32(*t, v);
    return v;
  };
  const auto& qkv = w.text.blocks[1].qkv;
  const char* parts[3] = {"q_proj", "k_proj", "v_proj"};
  for (int p = 0; p < 3; ++p) {
    const std::string prefix = std::string("text_model.encoder.layers.1.self_attn.") + parts[p];
    const std::vector<float> weight = raw(prefix + ".weight");
    const std::vector<float> bias = raw(prefix + ".bias");
    EXPECT_TRUE(std::equal(weight.begin(), weight.end(), qkv.weight.begin() + p * 64 * 64)) << p;
    EXPECT_TRUE(std::equal(bias.begin(), bias.end(), qkv.bias.begin() + p * 64)) << p;
  }
  // Hugging Face projections are nn.Linear weights already: [embed, width].
  EXPECT_EQ(w.vision.projection.weight, raw("visual_projection.weight"));
  EXPECT_EQ(w.text.projection.weight, raw("text_projection.weight"));
  EXPECT_EQ(w.vision.ln_pre.weight, raw("vision_model.pre_layrnorm.weight"));
  EXPECT_EQ(w.vision.ln_post.bias, raw("vision_model.post_layernorm.bias"));
  EXPECT_EQ(w.vision.blocks[0].fc2.weight, raw("vision_model.encoder.layers.0.mlp.fc2.weight"));
  EXPECT_EQ(w.text.ln_final.weight, raw("text_model.final_layer_norm.weight"));
}

TEST(ClipWeightsTest, RandomWeightsAreDeterministic) {
  const ClipArchitecture a = smallArchitecture();
  const ClipWeights w1 = randomClipWeights(a, 7);
  const ClipWeights w2 = randomClipWeights(a, 7);
  const ClipWeights w3 = randomClipWeights(a, 8);
  expectRounded(w1, w2, [](float v) { return v; });
  EXPECT_NE(w1.vision.blocks[0].qkv.weight, w3.vision.blocks[0].qkv.weight);
  EXPECT_NEAR(w1.logit_scale_log, std::log(100.0f), 1e-6);
  EXPECT_EQ(w1.vision.ln_pre.weight, std::vector<float>(128, 1.0f));
  EXPECT_EQ(w1.text.blocks[1].ln2.bias, std::vector<float>(64, 0.0f));
  // N(0, 0.02), biases included.
  for (const auto* v :
       {&w1.text.token_embedding, &w1.vision.blocks[1].fc1.weight, &w1.vision.blocks[0].qkv.bias}) {
    double sum = 0, sq = 0;
    for (const float x : *v) {
      sum += x;
      sq += double(x) * x;
    }
    const double mean = sum / v->size(), sd = std::sqrt(sq / v->size() - mean * mean);
    EXPECT_NEAR(mean, 0.0, 0.005);
    EXPECT_NEAR(sd, 0.02, 0.003);
  }
}

TEST(ClipWeightsTest, SaveLoadRoundTripsBothLayouts) {
  testing::TempDir dir;
  ClipArchitecture a = vitB32();
  a.vision_layers = 1;
  a.text_layers = 1;
  a.vocab_size = 1000;  // keeps the test fast; the widths, patch and grid are B/32's
  const ClipWeights w = randomClipWeights(a, 42);
  for (const ClipLayout layout : {ClipLayout::kHuggingFace, ClipLayout::kOpenClip}) {
    SCOPED_TRACE(layoutName(layout));
    const fs::path path = dir.path() / (std::string(layoutName(layout)) + ".safetensors");
    saveClipWeights(w, layout, DType::kF32, path);
    const ClipWeights back = loadClipWeights(path);
    EXPECT_EQ(back.layout, layout);
    expectArchitecture(back.architecture, a);
    expectRounded(w, back, [](float v) { return v; });
  }
  const fs::path half = dir.path() / "half.safetensors";
  saveClipWeights(w, ClipLayout::kOpenClip, DType::kF16, half);
  expectRounded(w, loadClipWeights(half), [](float v) { return halfToFloat(floatToHalf(v)); });
  EXPECT_EQ(SafetensorsFile::open(half).find("visual.proj")->dtype, DType::kF16);
}

TEST(ClipWeightsTest, DetectsTheReleasedArchitectures) {
  testing::TempDir dir;
  struct Case {
    ClipArchitecture a;
    ClipLayout layout;
    std::string describe;
  };
  std::vector<Case> cases = {
      {vitB32(), ClipLayout::kHuggingFace,
       "ViT-B/32 224 px (vision 768 x 2, text 512 x 1, embed 512)"},
      {vitB16(), ClipLayout::kOpenClip,
       "ViT-B/16 224 px (vision 768 x 2, text 512 x 1, embed 512)"},
      {vitL14(), ClipLayout::kHuggingFace,
       "ViT-L/14 224 px (vision 1024 x 2, text 768 x 1, embed 768)"},
  };
  EXPECT_EQ(vitB32().describe(), "ViT-B/32 224 px (vision 768 x 12, text 512 x 12, embed 512)");
  EXPECT_EQ(vitL14().describe(), "ViT-L/14 224 px (vision 1024 x 24, text 768 x 12, embed 768)");
  EXPECT_EQ(vitB16().grid(), 14);
  EXPECT_EQ(vitL14().visionTokens(), 257);
  for (Case& c : cases) {
    SCOPED_TRACE(c.describe);
    // Fewer blocks and a short vocabulary for speed; the real widths, patch and grid (the
    // tiny fixtures have the real vocabulary).
    c.a.vision_layers = 2;
    c.a.text_layers = 1;
    c.a.vocab_size = 1000;
    const fs::path path = dir.path() / "model.safetensors";
    saveClipWeights(randomClipWeights(c.a, 1), c.layout, DType::kBF16, path);
    const ClipWeights w = loadClipWeights(path);
    expectArchitecture(w.architecture, c.a);
    EXPECT_EQ(w.architecture.describe(), c.describe);
  }
}

class ClipWeightsErrorTest : public ::testing::Test {
 protected:
  // The small model in `layout`, rewritten through `edit`; returns the load error.
  std::string loadEdited(ClipLayout layout, const std::function<bool(TensorToWrite&)>& edit) {
    const fs::path original = dir_.path() / "original.safetensors";
    saveClipWeights(randomClipWeights(smallArchitecture(), 3), layout, DType::kF32, original);
    rewrite(original, path_, edit);
    return errorOf([&] { loadClipWeights(path_); });
  }

  testing::TempDir dir_;
  fs::path path_ = dir_.path() / "edited.safetensors";
};

TEST_F(ClipWeightsErrorTest, WrongShapeNamesTheTensorAndBothShapes) {
  std::vector<float> smaller(128 * 32, 0.0f);
  const std::string msg = loadEdited(ClipLayout::kOpenClip, [&](TensorToWrite& t) {
    if (t.name == "visual.proj") {
      t.shape = {128, 32};
      t.values = smaller;
    }
    return true;
  });
  EXPECT_THAT(msg, HasSubstr(path_.string() + ": "));
  EXPECT_THAT(msg, HasSubstr("tensor 'visual.proj' has shape [128, 32], expected [128, 64]"));

  std::vector<float> wide(64 * 65, 0.0f);
  EXPECT_THAT(loadEdited(ClipLayout::kHuggingFace,
                         [&](TensorToWrite& t) {
                           if (t.name == "text_model.encoder.layers.1.self_attn.k_proj.weight") {
                             t.shape = {64, 65};
                             t.values = wide;
                           }
                           return true;
                         }),
              HasSubstr("tensor 'text_model.encoder.layers.1.self_attn.k_proj.weight' has shape "
                        "[64, 65], expected [64, 64]"));
}

// Weights holding NaN or an infinity once loaded, and every similarity came out NaN.
TEST_F(ClipWeightsErrorTest, NonFiniteWeightsAreNamed) {
  std::vector<float> poisoned;
  const std::string nan = loadEdited(ClipLayout::kOpenClip, [&](TensorToWrite& t) {
    if (t.name == "visual.proj") {
      poisoned.assign(t.values.begin(), t.values.end());
      poisoned[77] = std::nanf("");
      t.values = poisoned;
    }
    return true;
  });
  EXPECT_THAT(nan, HasSubstr(path_.string() + ": tensor 'visual.proj' holds NaN (element "));
  const std::string inf = loadEdited(ClipLayout::kHuggingFace, [&](TensorToWrite& t) {
    if (t.name == "text_model.final_layer_norm.weight") {
      poisoned.assign(t.values.begin(), t.values.end());
      poisoned[3] = -INFINITY;
      t.values = poisoned;
    }
    return true;
  });
  EXPECT_THAT(inf, HasSubstr("tensor 'text_model.final_layer_norm.weight' holds an infinity "
                             "(element 3)"));
}

TEST_F(ClipWeightsErrorTest, MissingTensorIsNamed) {
  EXPECT_THAT(loadEdited(ClipLayout::kOpenClip,
                         [](TensorToWrite& t) { return t.name != "ln_final.weight"; }),
              HasSubstr("missing tensor 'ln_final.weight'"));
  EXPECT_THAT(loadEdited(ClipLayout::kHuggingFace,
                         [](TensorToWrite& t) {
                           return t.name != "text_model.encoder.layers.0.mlp.fc2.bias";
                         }),
              HasSubstr("missing tensor 'text_model.encoder.layers.0.mlp.fc2.bias'"));
  EXPECT_THAT(loadEdited(ClipLayout::kHuggingFace,
                         [](TensorToWrite& t) { return t.name != "logit_scale"; }),
              HasSubstr("missing tensor 'logit_scale'"));
  // A whole block gone from the middle: the gap is reported, not silently fewer layers.
  EXPECT_THAT(loadEdited(ClipLayout::kOpenClip,
                         [](TensorToWrite& t) {
                           return t.name.rfind("visual.transformer.resblocks.0.", 0) != 0;
                         }),
              HasSubstr("missing tensor 'visual.transformer.resblocks.0.ln_1.weight'"));
  EXPECT_THAT(loadEdited(ClipLayout::kOpenClip,
                         [](TensorToWrite& t) { return t.name != "visual.conv1.weight"; }),
              HasSubstr("missing tensor 'visual.conv1.weight'"));
}

TEST_F(ClipWeightsErrorTest, IntegerTensorWhereAWeightBelongs) {
  saveClipWeights(randomClipWeights(smallArchitecture(), 3), ClipLayout::kOpenClip, DType::kF32,
                  path_);
  // Patch the header in place: I32 has F32's size, so only the dtype is wrong.
  std::string bytes;
  {
    std::ifstream in(path_, std::ios::binary);
    bytes.assign(std::istreambuf_iterator<char>(in), {});
  }
  const size_t entry = bytes.find("\"ln_final.bias\":{");
  ASSERT_NE(entry, std::string::npos);
  const size_t dtype = bytes.find("\"dtype\":\"F32\"", entry);
  ASSERT_NE(dtype, std::string::npos);
  bytes.replace(dtype, 13, "\"dtype\":\"I32\"");
  std::ofstream(path_, std::ios::binary) << bytes;
  EXPECT_THAT(errorOf([&] { loadClipWeights(path_); }),
              HasSubstr("tensor 'ln_final.bias' is I32, expected a float type (F32, F16 or BF16)"));
}

TEST_F(ClipWeightsErrorTest, UnknownLayout) {
  const std::vector<float> values = {1, 2};
  writeSafetensors(path_, std::vector<TensorToWrite>{{"encoder.weight", DType::kF32, {2}, values}});
  const std::string msg = errorOf([&] { loadClipWeights(path_); });
  EXPECT_THAT(msg, HasSubstr(path_.string() + ": "));
  EXPECT_THAT(msg, HasSubstr("neither a Hugging Face CLIPModel nor an OpenCLIP checkpoint (no "
                             "vision_model.* or visual.* tensors)"));
  EXPECT_THAT(errorOf([&] { loadClipWeights(dir_.path() / "absent.safetensors"); }),
              HasSubstr("absent.safetensors: file not found"));
}

TEST_F(ClipWeightsErrorTest, MalformedArchitecture) {
  std::vector<float> rows(18 * 128, 0.0f);
  EXPECT_THAT(loadEdited(ClipLayout::kOpenClip,
                         [&](TensorToWrite& t) {
                           if (t.name == "visual.positional_embedding") {
                             t.shape = {18, 128};
                             t.values = rows;
                           }
                           return true;
                         }),
              HasSubstr("tensor 'visual.positional_embedding' has 18 rows, expected a square "
                        "patch grid plus the class token"));

  ClipArchitecture odd = smallArchitecture();
  odd.vision_width = 96;
  saveClipWeights(randomClipWeights(odd, 1), ClipLayout::kHuggingFace, DType::kF32, path_);
  EXPECT_THAT(errorOf([&] { loadClipWeights(path_); }),
              HasSubstr("vision width 96 is not a multiple of CLIP's 64 channels per head"));
}

}  // namespace
}  // namespace cow::nn
