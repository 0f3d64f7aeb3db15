#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <numeric>
#include <random>
#include <string>
#include <vector>

#include "engine/error.hpp"
#include "engine/threads.hpp"
#include "nn/clip_model.hpp"
#include "nn/clip_weights.hpp"
#include "nn/gemm.hpp"
#include "nn/safetensors.hpp"

namespace cow::nn {
namespace {

const std::filesystem::path kFixtures = COW_CLIP_FIXTURES;

std::vector<float> readTensor(const SafetensorsFile& file, const std::string& name) {
  const StoredTensor* t = file.find(name);
  EXPECT_NE(t, nullptr) << name;
  if (t == nullptr) return {};
  std::vector<float> values(static_cast<size_t>(t->elements()));
  file.readF32(*t, values);
  return values;
}

std::vector<int32_t> toIds(const std::vector<float>& values) {
  std::vector<int32_t> ids(values.size());
  for (size_t i = 0; i < values.size(); ++i) ids[i] = static_cast<int32_t>(values[i]);
  return ids;
}

float maxAbsDiff(const std::vector<float>& a, const std::vector<float>& b) {
  EXPECT_EQ(a.size(), b.size());
  float m = 0;
  for (size_t i = 0; i < std::min(a.size(), b.size()); ++i) m = std::max(m, std::abs(a[i] - b[i]));
  return m;
}

double cosine(const std::vector<float>& a, const std::vector<float>& b) {
  double ab = 0, aa = 0, bb = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    ab += static_cast<double>(a[i]) * b[i];
    aa += static_cast<double>(a[i]) * a[i];
    bb += static_cast<double>(b[i]) * b[i];
  }
  return ab / std::sqrt(aa * bb + 1e-30);
}

// ---- A small model of the test's own, and a plain double-precision forward to check it. ----

void fill(std::vector<float>& v, size_t n, std::mt19937& rng, float stddev) {
  std::normal_distribution<float> dist(0.0f, stddev);
  v.resize(n);
  for (float& x : v) x = dist(rng);
}

LinearWeights linear(int32_t in, int32_t out, std::mt19937& rng, bool bias) {
  LinearWeights l;
  l.in = in;
  l.out = out;
  fill(l.weight, static_cast<size_t>(in) * out, rng, 0.05f);
  if (bias) fill(l.bias, static_cast<size_t>(out), rng, 0.02f);
  return l;
}

LayerNormWeights layerNorm(int32_t w, std::mt19937& rng) {
  LayerNormWeights ln;
  fill(ln.weight, static_cast<size_t>(w), rng, 0.1f);
  for (float& g : ln.weight) g += 1.0f;
  fill(ln.bias, static_cast<size_t>(w), rng, 0.05f);
  return ln;
}

std::vector<BlockWeights> blocks(int32_t layers, int32_t w, std::mt19937& rng) {
  std::vector<BlockWeights> out;
  for (int32_t l = 0; l < layers; ++l) {
    BlockWeights b;
    b.ln1 = layerNorm(w, rng);
    b.qkv = linear(w, 3 * w, rng, true);
    b.out = linear(w, w, rng, true);
    b.ln2 = layerNorm(w, rng);
    b.fc1 = linear(w, 4 * w, rng, true);
    b.fc2 = linear(4 * w, w, rng, true);
    out.push_back(std::move(b));
  }
  return out;
}

ClipWeights smallModel() {
  std::mt19937 rng(7);
  ClipWeights m;
  ClipArchitecture& a = m.architecture;
  a.vision_width = 128;
  a.vision_layers = 2;
  a.vision_heads = 2;
  a.patch_size = 8;
  a.image_size = 32;
  a.text_width = 64;
  a.text_layers = 2;
  a.text_heads = 1;
  a.context_length = 20;
  a.vocab_size = 100;
  a.embed_dim = 32;
  const int32_t vw = a.vision_width, tw = a.text_width;
  fill(m.vision.patch_embedding, static_cast<size_t>(vw) * 3 * 8 * 8, rng, 0.05f);
  fill(m.vision.class_embedding, static_cast<size_t>(vw), rng, 0.5f);
  fill(m.vision.positional_embedding, static_cast<size_t>(a.visionTokens()) * vw, rng, 0.1f);
  m.vision.ln_pre = layerNorm(vw, rng);
  m.vision.blocks = blocks(a.vision_layers, vw, rng);
  m.vision.ln_post = layerNorm(vw, rng);
  m.vision.projection = linear(vw, a.embed_dim, rng, false);
  fill(m.text.token_embedding, static_cast<size_t>(a.vocab_size) * tw, rng, 0.5f);
  fill(m.text.positional_embedding, static_cast<size_t>(a.context_length) * tw, rng, 0.1f);
  m.text.blocks = blocks(a.text_layers, tw, rng);
  m.text.ln_final = layerNorm(tw, rng);
  m.text.projection = linear(tw, a.embed_dim, rng, false);
  return m;
}

using Mat = std::vector<double>;  // row-major, width given alongside

Mat refLayerNorm(const Mat& x, int64_t w, const LayerNormWeights& ln) {
  Mat y(x.size());
  for (size_t r = 0; r < x.size() / w; ++r) {
    double mean = 0, var = 0;
    for (int64_t i = 0; i < w; ++i) mean += x[r * w + i];
    mean /= w;
    for (int64_t i = 0; i < w; ++i) var += (x[r * w + i] - mean) * (x[r * w + i] - mean);
    var /= w;
    for (int64_t i = 0; i < w; ++i)
      y[r * w + i] = (x[r * w + i] - mean) / std::sqrt(var + 1e-5) * ln.weight[i] + ln.bias[i];
  }
  return y;
}

Mat refLinear(const Mat& x, const LinearWeights& l) {
  const size_t rows = x.size() / l.in;
  Mat y(rows * l.out);
  for (size_t r = 0; r < rows; ++r)
    for (int32_t o = 0; o < l.out; ++o) {
      double s = l.bias.empty() ? 0.0 : l.bias[o];
      for (int32_t i = 0; i < l.in; ++i) s += x[r * l.in + i] * l.weight[o * l.in + i];
      y[r * l.out + o] = s;
    }
  return y;
}

// Runs the blocks; `override_prob` (image final block, head, column, delta) perturbs one class-
// token attention probability, for a finite-difference check of Grad-CAM's gradient.
struct Perturb {
  int64_t head = -1, column = 0;
  double delta = 0;
};

void refBlocks(Mat& x, int64_t tokens, int64_t w, const std::vector<BlockWeights>& bs, bool causal,
               const Perturb& perturb, std::vector<double>* last_probs) {
  const int64_t heads = w / 64;
  for (size_t l = 0; l < bs.size(); ++l) {
    const BlockWeights& b = bs[l];
    const Mat qkv = refLinear(refLayerNorm(x, w, b.ln1), b.qkv);
    Mat o(static_cast<size_t>(tokens * w), 0.0);
    for (int64_t h = 0; h < heads; ++h)
      for (int64_t i = 0; i < tokens; ++i) {
        std::vector<double> p(tokens, 0.0);
        double m = -1e300;
        const int64_t n = causal ? i + 1 : tokens;
        for (int64_t j = 0; j < n; ++j) {
          double s = 0;
          for (int64_t c = 0; c < 64; ++c)
            s += qkv[i * 3 * w + h * 64 + c] * qkv[j * 3 * w + w + h * 64 + c];
          p[j] = s / 8.0;
          m = std::max(m, p[j]);
        }
        double sum = 0;
        for (int64_t j = 0; j < n; ++j) sum += (p[j] = std::exp(p[j] - m));
        for (int64_t j = 0; j < n; ++j) p[j] /= sum;
        const bool last = l + 1 == bs.size();
        if (last && i == 0 && h == perturb.head) p[perturb.column] += perturb.delta;
        if (last && last_probs != nullptr)
          for (int64_t j = 0; j < tokens; ++j) (*last_probs)[(h * tokens + i) * tokens + j] = p[j];
        for (int64_t j = 0; j < n; ++j)
          for (int64_t c = 0; c < 64; ++c)
            o[i * w + h * 64 + c] += p[j] * qkv[j * 3 * w + 2 * w + h * 64 + c];
      }
    const Mat a = refLinear(o, b.out);
    for (size_t i = 0; i < x.size(); ++i) x[i] += a[i];
    Mat hdn = refLinear(refLayerNorm(x, w, b.ln2), b.fc1);
    for (double& v : hdn) v = v / (1.0 + std::exp(-1.702 * v));
    const Mat f = refLinear(hdn, b.fc2);
    for (size_t i = 0; i < x.size(); ++i) x[i] += f[i];
  }
}

std::vector<double> refProject(const Mat& row, const LayerNormWeights& ln,
                               const LinearWeights& proj) {
  Mat y = refLinear(refLayerNorm(row, proj.in, ln), proj);
  double n = 0;
  for (double v : y) n += v * v;
  for (double& v : y) v /= std::sqrt(n);
  return y;
}

std::vector<double> refImage(const ClipWeights& m, const float* pixels, const Perturb& perturb = {},
                             std::vector<double>* probs = nullptr) {
  const ClipArchitecture& a = m.architecture;
  const int64_t w = a.vision_width, p = a.patch_size, g = a.grid(), s = a.image_size,
                t = a.visionTokens();
  Mat x(static_cast<size_t>(t * w));
  for (int64_t c = 0; c < w; ++c)
    x[c] = m.vision.class_embedding[c] + m.vision.positional_embedding[c];
  for (int64_t gy = 0; gy < g; ++gy)
    for (int64_t gx = 0; gx < g; ++gx)
      for (int64_t o = 0; o < w; ++o) {
        double sum = 0;
        for (int64_t ch = 0; ch < 3; ++ch)
          for (int64_t y = 0; y < p; ++y)
            for (int64_t xx = 0; xx < p; ++xx)
              sum += m.vision.patch_embedding[((o * 3 + ch) * p + y) * p + xx] *
                     pixels[(ch * s + gy * p + y) * s + gx * p + xx];
        const int64_t tok = 1 + gy * g + gx;
        x[tok * w + o] = sum + m.vision.positional_embedding[tok * w + o];
      }
  x = refLayerNorm(x, w, m.vision.ln_pre);
  refBlocks(x, t, w, m.vision.blocks, false, perturb, probs);
  return refProject(Mat(x.begin(), x.begin() + w), m.vision.ln_post, m.vision.projection);
}

std::vector<double> refText(const ClipWeights& m, const int32_t* ids) {
  const ClipArchitecture& a = m.architecture;
  const int64_t w = a.text_width, ctx = a.context_length;
  Mat x(static_cast<size_t>(ctx * w));
  for (int64_t t = 0; t < ctx; ++t)
    for (int64_t c = 0; c < w; ++c)
      x[t * w + c] =
          m.text.token_embedding[ids[t] * w + c] + m.text.positional_embedding[t * w + c];
  refBlocks(x, ctx, w, m.text.blocks, true, {}, nullptr);
  const int64_t end = std::max_element(ids, ids + ctx) - ids;
  return refProject(Mat(x.begin() + end * w, x.begin() + (end + 1) * w), m.text.ln_final,
                    m.text.projection);
}

std::vector<float> randomPixels(int64_t n, int32_t size, uint32_t seed) {
  std::mt19937 rng(seed);
  std::vector<float> p;
  fill(p, static_cast<size_t>(n) * 3 * size * size, rng, 1.0f);
  return p;
}

std::vector<int32_t> randomTokens(int64_t n, const ClipArchitecture& a, uint32_t seed) {
  std::mt19937 rng(seed);
  std::vector<int32_t> ids(static_cast<size_t>(n * a.context_length), 0);
  for (int64_t i = 0; i < n; ++i) {
    const int32_t len = 2 + static_cast<int32_t>(rng() % (a.context_length - 2));
    int32_t* row = ids.data() + i * a.context_length;
    row[0] = a.vocab_size - 2;
    for (int32_t t = 1; t < len - 1; ++t)
      row[t] = 1 + static_cast<int32_t>(rng() % (a.vocab_size - 3));
    row[len - 1] = a.vocab_size - 1;
  }
  return ids;
}

TEST(ClipModel, ImagesMatchPlainForward) {
  const ClipWeights m = smallModel();
  ClipModel model(m);
  const int64_t n = 5, e = m.architecture.embed_dim;
  const std::vector<float> pixels = randomPixels(n, m.architecture.image_size, 1);
  std::vector<float> features(n * e);
  model.encodeImages(pixels, n, features);
  const int64_t t = m.architecture.visionTokens(), per = m.architecture.vision_heads * t * t;
  ASSERT_EQ(model.lastAttention().size(), static_cast<size_t>(n * per));
  for (int64_t i = 0; i < n; ++i) {
    std::vector<double> probs(per);
    const std::vector<double> ref = refImage(m, pixels.data() + i * 3 * 32 * 32, {}, &probs);
    for (int64_t c = 0; c < e; ++c) EXPECT_NEAR(features[i * e + c], ref[c], 2e-5) << i << " " << c;
    for (int64_t k = 0; k < per; ++k)
      EXPECT_NEAR(model.lastAttention()[i * per + k], probs[k], 2e-6) << i << " " << k;
  }
}

TEST(ClipModel, TextsMatchPlainForward) {
  const ClipWeights m = smallModel();
  ClipModel model(m);
  const int64_t n = 6, e = m.architecture.embed_dim;
  const std::vector<int32_t> ids = randomTokens(n, m.architecture, 3);
  std::vector<float> features(n * e);
  model.encodeText(ids, n, features);
  for (int64_t i = 0; i < n; ++i) {
    const std::vector<double> ref = refText(m, ids.data() + i * m.architecture.context_length);
    for (int64_t c = 0; c < e; ++c) EXPECT_NEAR(features[i * e + c], ref[c], 2e-5) << i << " " << c;
  }
}

TEST(ClipModel, GradCamMatchesFiniteDifferences) {
  const ClipWeights m = smallModel();
  ClipModel model(m);
  const ClipArchitecture& a = m.architecture;
  const int64_t n = 2, e = a.embed_dim, cells = a.grid() * a.grid(), t = a.visionTokens();
  const std::vector<float> pixels = randomPixels(n, a.image_size, 5);
  std::vector<float> text(n * e), relevance(n * cells), scores(n), features(n * e);
  model.encodeText(randomTokens(n, a, 9), n, text);
  model.gradCam(pixels, n, text, relevance, scores, features);
  for (int64_t i = 0; i < n; ++i) {
    const float* px = pixels.data() + i * 3 * 32 * 32;
    std::vector<double> probs(a.vision_heads * t * t);
    const std::vector<double> f0 = refImage(m, px, {}, &probs);
    double s0 = 0;
    for (int64_t c = 0; c < e; ++c) s0 += 100.0 * f0[c] * text[i * e + c];
    EXPECT_NEAR(scores[i], s0, 1e-3);
    for (int64_t j = 1; j < t; ++j) {
      double cam = 0;
      for (int64_t h = 0; h < a.vision_heads; ++h) {
        const double d = 1e-4;
        double sp = 0, sm = 0;
        const std::vector<double> fp = refImage(m, px, {h, j, d});
        const std::vector<double> fm = refImage(m, px, {h, j, -d});
        for (int64_t c = 0; c < e; ++c) {
          sp += 100.0 * fp[c] * text[i * e + c];
          sm += 100.0 * fm[c] * text[i * e + c];
        }
        cam += std::max((sp - sm) / (2 * d) * probs[h * t * t + j], 0.0);
      }
      cam /= a.vision_heads;
      EXPECT_NEAR(relevance[i * cells + j - 1], cam, 2e-3 * (1 + std::abs(cam))) << i << " " << j;
    }
  }
}

// Everything of one image (text) is byte-identical alone, in a batch, on 1 or 2 threads.
void expectDeterministic(const ClipWeights& m, Precision precision) {
  ClipModel model(m, {precision});
  const ClipArchitecture& a = m.architecture;
  const int64_t n = 7, e = a.embed_dim, cells = a.grid() * a.grid(), s = a.image_size;
  const std::vector<float> pixels = randomPixels(n, s, 11);
  const std::vector<int32_t> ids = randomTokens(n, a, 13);
  std::vector<float> text(n * e), feat(n * e), rel(n * cells), score(n), gfeat(n * e);
  {
    const ThreadLimit limit(2);
    model.encodeText(ids, n, text);
    model.encodeImages(pixels, n, feat);
    model.gradCam(pixels, n, text, rel, score, gfeat);
  }
  EXPECT_EQ(std::memcmp(feat.data(), gfeat.data(), feat.size() * 4), 0);
  for (int32_t threads : {1, 2})
    for (int64_t i = 0; i < n; ++i) {  // every position in a chunk of images
      const ThreadLimit limit(threads);
      std::vector<float> t1(e), f1(e), r1(cells), s1(1), g1(e);
      model.encodeText(std::span(ids).subspan(i * a.context_length, a.context_length), 1, t1);
      model.encodeImages(std::span(pixels).subspan(i * 3 * s * s, 3 * s * s), 1, f1);
      model.gradCam(std::span(pixels).subspan(i * 3 * s * s, 3 * s * s), 1,
                    std::span(text).subspan(i * e, e), r1, s1, g1);
      EXPECT_EQ(std::memcmp(t1.data(), text.data() + i * e, e * 4), 0) << threads << " " << i;
      EXPECT_EQ(std::memcmp(f1.data(), feat.data() + i * e, e * 4), 0) << threads << " " << i;
      EXPECT_EQ(std::memcmp(r1.data(), rel.data() + i * cells, cells * 4), 0)
          << threads << " " << i;
      EXPECT_EQ(std::memcmp(s1.data(), score.data() + i, 4), 0) << threads << " " << i;
    }
}

TEST(ClipModel, DeterministicAcrossBatchesAndThreadsF32) {
  expectDeterministic(smallModel(), Precision::kF32);
}

TEST(ClipModel, DeterministicAcrossBatchesAndThreadsBf16) {
  expectDeterministic(smallModel(), Precision::kBF16);
}

// The layers a bf16 model multiplies in f32: all of them on a CPU without row-stable bf16
// kernels, none in f32.
TEST(ClipModel, CountsItsLayersAndThoseThatEmulateBf16) {
  const ClipWeights w = smallModel();
  ClipModel f32(w), bf16(w, {Precision::kBF16});
  const int32_t layers =
      4 * static_cast<int32_t>(w.vision.blocks.size() + w.text.blocks.size()) + 1;
  EXPECT_EQ(f32.linearLayers(), layers);
  EXPECT_EQ(bf16.linearLayers(), layers);
  EXPECT_EQ(f32.bf16EmulatedLayers(), 0);
  if (nativeBf16Gemm())
    EXPECT_LT(bf16.bf16EmulatedLayers(), layers);
  else
    EXPECT_EQ(bf16.bf16EmulatedLayers(), layers);
}

TEST(ClipModel, Bf16CloseToF32) {
  const ClipWeights m = smallModel();
  ClipModel f32(m), bf16(m, {Precision::kBF16});
  const int64_t n = 3, e = m.architecture.embed_dim;
  const std::vector<float> pixels = randomPixels(n, m.architecture.image_size, 2);
  std::vector<float> a(n * e), b(n * e);
  f32.encodeImages(pixels, n, a);
  bf16.encodeImages(pixels, n, b);
  EXPECT_GE(cosine(a, b), 0.999);
}

TEST(ClipModel, RejectsBadInput) {
  const ClipWeights m = smallModel();
  ClipModel model(m);
  std::vector<float> features(32);
  std::vector<float> pixels(3 * 32 * 32 - 1);
  EXPECT_THROW(model.encodeImages(pixels, 1, features), Error);
  std::vector<int32_t> ids(20, 0);
  ids[3] = 100;  // past the vocabulary
  EXPECT_THROW(model.encodeText(ids, 1, features), Error);
}

// ---- The reference fixtures exported from PyTorch. ----

struct Reference {
  std::vector<float> pixels, image_features, text_features, logits, attention, gradcam_text,
      gradcam_score, gradcam_relevance;
  std::vector<int32_t> tokens;
};

Reference readReference(const std::string& name) {
  const SafetensorsFile f = SafetensorsFile::open(kFixtures / name);
  Reference r;
  r.pixels = readTensor(f, "pixels");
  r.tokens = toIds(readTensor(f, "tokens"));
  r.image_features = readTensor(f, "image_features");
  r.text_features = readTensor(f, "text_features");
  r.logits = readTensor(f, "logits_per_image");
  r.attention = readTensor(f, "attention");
  r.gradcam_text = readTensor(f, "gradcam_text");
  r.gradcam_score = readTensor(f, "gradcam_score");
  r.gradcam_relevance = readTensor(f, "gradcam_relevance");
  return r;
}

struct Outputs {
  std::vector<float> image, text, logits, attention, relevance, score;
};

Outputs runReference(ClipModel& model, const Reference& r) {
  const int64_t e = model.embedDim(), ni = 3, nt = 4;
  Outputs o;
  o.image.resize(ni * e);
  o.text.resize(nt * e);
  model.encodeImages(r.pixels, ni, o.image);
  o.attention.assign(model.lastAttention().begin(), model.lastAttention().end());
  model.encodeText(r.tokens, nt, o.text);
  o.logits.resize(ni * nt);
  for (int64_t i = 0; i < ni; ++i)
    for (int64_t t = 0; t < nt; ++t) {
      float s = 0;
      for (int64_t c = 0; c < e; ++c) s += o.image[i * e + c] * o.text[t * e + c];
      o.logits[i * nt + t] = model.logitScale() * s;
    }
  const int64_t cells = model.architecture().grid() * model.architecture().grid();
  o.relevance.resize(ni * cells);
  o.score.resize(ni);
  std::vector<float> features(ni * e);
  model.gradCam(r.pixels, ni, r.gradcam_text, o.relevance, o.score, features);
  return o;
}

class ClipModelReference : public ::testing::TestWithParam<std::string> {};

TEST_P(ClipModelReference, F32MatchesTorch) {
  const std::string layout = GetParam();
  const Reference r = readReference("tiny-" + layout + "-reference.safetensors");
  ClipModel model(loadClipWeights(kFixtures / ("tiny-" + layout + ".safetensors")));
  const Outputs o = runReference(model, r);
  EXPECT_LT(maxAbsDiff(o.image, r.image_features), 1e-4f);
  EXPECT_LT(maxAbsDiff(o.text, r.text_features), 1e-4f);
  EXPECT_LT(maxAbsDiff(o.logits, r.logits), 1e-2f);  // 100x the features
  EXPECT_LT(maxAbsDiff(o.attention, r.attention), 1e-4f);
  EXPECT_LT(maxAbsDiff(o.score, r.gradcam_score), 1e-2f);
  EXPECT_LT(maxAbsDiff(o.relevance, r.gradcam_relevance), 1e-4f);
}

TEST_P(ClipModelReference, Bf16CloseToTorch) {
  const std::string layout = GetParam();
  const Reference r = readReference("tiny-" + layout + "-reference.safetensors");
  ClipModel model(loadClipWeights(kFixtures / ("tiny-" + layout + ".safetensors")),
                  {Precision::kBF16});
  const Outputs o = runReference(model, r);
  EXPECT_GE(cosine(o.image, r.image_features), 0.999);
  EXPECT_GE(cosine(o.text, r.text_features), 0.999);
  // Relevance clamps a product of two perturbed quantities: it moves more than the features. With
  // the bf16-stored weights the f32 path (itself within 1e-4 of torch) lands at ~0.9985.
  EXPECT_GE(cosine(o.relevance, r.gradcam_relevance), 0.995);
  EXPECT_GE(cosine(o.attention, r.attention), 0.999);
}

TEST_P(ClipModelReference, RoundedWeightFilesCloseToTorch) {
  const std::string layout = GetParam();
  const Reference r = readReference("tiny-" + layout + "-reference.safetensors");
  const std::string file =
      layout == "hf" ? "tiny-hf-f16.safetensors" : "tiny-openclip-bf16.safetensors";
  ClipModel model(loadClipWeights(kFixtures / file));
  const Outputs o = runReference(model, r);
  EXPECT_GE(cosine(o.image, r.image_features), 0.999);
  EXPECT_GE(cosine(o.text, r.text_features), 0.999);
  // Relevance clamps a product of two perturbed quantities: it moves more than the features. With
  // the bf16-stored weights the f32 path (itself within 1e-4 of torch) lands at ~0.9985.
  EXPECT_GE(cosine(o.relevance, r.gradcam_relevance), 0.995);
  EXPECT_GE(cosine(o.attention, r.attention), 0.999);
}

INSTANTIATE_TEST_SUITE_P(ClipModel, ClipModelReference, ::testing::Values("hf", "openclip"));

TEST(Gemm, MatchesPlainProduct) {
  std::mt19937 rng(3);
  const int32_t k = 70, n = 33;
  const int64_t m = 9;
  std::vector<float> w, b, x;
  fill(w, static_cast<size_t>(k) * n, rng, 1.0f);
  fill(b, static_cast<size_t>(n), rng, 1.0f);
  fill(x, static_cast<size_t>(m) * k, rng, 1.0f);
  for (const bool gelu : {false, true}) {
    PackedLinear lin(w, b, k, n,
                     {GemmType::kF32, GemmType::kF32,
                      gelu ? GemmActivation::kQuickGelu : GemmActivation::kNone, true});
    lin.prepare(m);
    std::vector<float> y(m * n, 0.5f);
    lin.run(x.data(), y.data(), m);
    for (int64_t r = 0; r < m; ++r)
      for (int32_t o = 0; o < n; ++o) {
        double s = b[o];
        for (int32_t i = 0; i < k; ++i) s += static_cast<double>(x[r * k + i]) * w[o * k + i];
        if (gelu) s = s / (1 + std::exp(-1.702 * s));
        EXPECT_NEAR(y[r * n + o], s + 0.5, 1e-4) << r << " " << o;
      }
  }
}

// The rows of x in a random order, each row `row_bytes` long.
std::vector<std::byte> permuteRows(const std::byte* x, int64_t rows, size_t row_bytes,
                                   const std::vector<int64_t>& order) {
  std::vector<std::byte> out(static_cast<size_t>(rows) * row_bytes);
  for (int64_t r = 0; r < rows; ++r)
    std::memcpy(out.data() + r * row_bytes, x + order[r] * row_bytes, row_bytes);
  return out;
}

// Whether every row of the layer's product keeps its bits when the rows come in another order
// (and, with share_rows, when the product runs in row halves).
void expectRowsIndependentOfTheirPosition(const PackedLinear& lin, int64_t rows, std::mt19937& rng,
                                          const std::string& what, bool share_rows = false) {
  const LinearOptions& o = lin.options();
  const size_t in_bytes = o.input == GemmType::kBF16 ? 2 : 4;
  const size_t out_bytes = o.output == GemmType::kBF16 ? 2 : 4;
  const size_t in_row = lin.in() * in_bytes, out_row = lin.out() * out_bytes;
  std::vector<float> x;
  fill(x, static_cast<size_t>(rows) * lin.in(), rng, 1.0f);
  std::vector<std::byte> input(x.size() * in_bytes);
  if (o.input == GemmType::kBF16)
    toBfloat16(x.data(), reinterpret_cast<uint16_t*>(input.data()), static_cast<int64_t>(x.size()));
  else
    std::memcpy(input.data(), x.data(), input.size());
  std::vector<int64_t> order(rows);
  std::iota(order.begin(), order.end(), 0);
  std::shuffle(order.begin(), order.end(), rng);
  const std::vector<std::byte> permuted = permuteRows(input.data(), rows, in_row, order);
  // The old y of an accumulating layer comes in the same order as its rows.
  std::vector<float> old;
  fill(old, static_cast<size_t>(rows) * lin.out(), rng, 1.0f);
  std::vector<std::byte> y(static_cast<size_t>(rows) * out_row);
  if (o.output == GemmType::kBF16)
    toBfloat16(old.data(), reinterpret_cast<uint16_t*>(y.data()), static_cast<int64_t>(old.size()));
  else
    std::memcpy(y.data(), old.data(), y.size());
  std::vector<std::byte> y_permuted = permuteRows(y.data(), rows, out_row, order);
  lin.run(input.data(), y.data(), rows);
  lin.run(permuted.data(), y_permuted.data(), rows, share_rows);
  for (int64_t r = 0; r < rows; ++r)
    EXPECT_EQ(std::memcmp(y_permuted.data() + r * out_row, y.data() + order[r] * out_row, out_row),
              0)
        << what << ": rows " << rows << ", row " << order[r] << " at position " << r;
}

// Padded to rowStableCount(), every row of a product has the same bits at every position
// (oneDNN's AVX2 kernels compute the last rows of most counts otherwise).
TEST(Gemm, RowStableCountMakesRowsIndependentOfTheirPosition) {
  std::mt19937 rng(5);
  const int32_t k = 192, n = 320;
  std::vector<float> w;
  fill(w, static_cast<size_t>(k) * n, rng, 1.0f);
  for (GemmType type : {GemmType::kF32, GemmType::kBF16}) {
    for (int64_t rows : {int64_t{7}, int64_t{68}, int64_t{200}}) {
      const int64_t stable = rowStableCount(rows, type);
      EXPECT_GE(stable, rows);
      EXPECT_LT(stable, rows + 48);
      EXPECT_EQ(rowStableCount(rows, type), stable) << "cached";
      PackedLinear lin(w, {}, k, n, {type, GemmType::kF32});
      lin.prepare(stable);
      expectRowsIndependentOfTheirPosition(lin, stable, rng,
                                           type == GemmType::kBF16 ? "bf16" : "f32");
    }
  }
}

// The encoders' bf16 layers (bias, quick GELU with a bf16 output, residual sums) at the vision
// tower's and the text tower's counts, whole and (native kernels) shared in row halves, or
// (emulated) in two column tiles: position-independent rows (native kernels are checked when
// prepared), and the product of the bf16-rounded values.
TEST(Gemm, Bf16LayersGiveRowsTheirBitsAtEveryPositionAndTheProduct) {
  std::mt19937 rng(8);
  const int32_t k = 256, n = 640;
  std::vector<float> w, b, x, old;
  fill(w, static_cast<size_t>(k) * n, rng, 0.1f);
  fill(b, static_cast<size_t>(n), rng, 1.0f);
  const auto rounded = [](std::vector<float> v) {
    std::vector<uint16_t> bits(v.size());
    toBfloat16(v.data(), bits.data(), static_cast<int64_t>(v.size()));
    fromBfloat16(bits.data(), v.data(), static_cast<int64_t>(v.size()));
    return v;
  };
  const std::vector<float> wr = rounded(w);
  struct Case {
    const char* name;
    LinearOptions options;
  };
  const Case cases[] = {
      {"plain", {GemmType::kBF16, GemmType::kF32, GemmActivation::kNone, false}},
      {"gelu to bf16", {GemmType::kBF16, GemmType::kBF16, GemmActivation::kQuickGelu, false}},
      {"residual", {GemmType::kBF16, GemmType::kF32, GemmActivation::kNone, true}}};
  for (const Case& c : cases) {
    PackedLinear lin(w, b, k, n, c.options);
    const int64_t rows = rowStableCount(200, GemmType::kBF16);
    lin.prepare(rows);
    lin.prepare(64);
    EXPECT_EQ(lin.columnTiles(), lin.emulatesBf16() ? 2 : 1);
    for (const bool share : {false, true}) {
      expectRowsIndependentOfTheirPosition(lin, rows, rng, c.name, share);
      expectRowsIndependentOfTheirPosition(lin, 64, rng, c.name, share);
    }

    const int64_t m = 64;
    fill(x, static_cast<size_t>(m) * k, rng, 1.0f);
    fill(old, static_cast<size_t>(m) * n, rng, 1.0f);
    std::vector<uint16_t> xb(x.size());
    toBfloat16(x.data(), xb.data(), static_cast<int64_t>(x.size()));
    const std::vector<float> xr = rounded(x);
    const bool bf16_out = c.options.output == GemmType::kBF16;
    std::vector<float> y = old;
    std::vector<uint16_t> yb(old.size());
    if (bf16_out) {
      lin.run(xb.data(), yb.data(), m);
      fromBfloat16(yb.data(), y.data(), static_cast<int64_t>(y.size()));
    } else {
      lin.run(xb.data(), y.data(), m);
    }
    for (int64_t r = 0; r < m; ++r)
      for (int32_t o = 0; o < n; ++o) {
        double s = b[o];
        for (int32_t i = 0; i < k; ++i) s += static_cast<double>(xr[r * k + i]) * wr[o * k + i];
        if (c.options.activation == GemmActivation::kQuickGelu) s = s / (1 + std::exp(-1.702 * s));
        if (c.options.accumulate) s += old[r * n + o];
        // f32 sums of exact products; a bf16 output keeps 8 bits.
        const double tolerance = bf16_out ? 1e-5 + std::abs(s) / 256 : 1e-4;
        EXPECT_NEAR(y[r * n + o], s, tolerance) << c.name << " " << r << " " << o;
      }
  }
}

// rowsAgreeAcrossCounts against the products at each count computed here: it says yes exactly
// where the rows of the smaller products carry the bits of the first rows of the largest.
TEST(Gemm, RowsAgreeAcrossCountsWhereTheFirstRowsKeepTheirBits) {
  std::mt19937 rng(9);
  const int32_t k = 96, n = 320;
  const int64_t more = 200;
  const std::vector<int64_t> fewer = {1, 7, 50, 150};
  std::vector<float> w, b;
  fill(w, static_cast<size_t>(k) * n, rng, 0.1f);
  fill(b, static_cast<size_t>(n), rng, 1.0f);
  for (const GemmType type : {GemmType::kF32, GemmType::kBF16})
    for (const bool accumulate : {false, true}) {
      PackedLinear lin(w, b, k, n, {type, GemmType::kF32, GemmActivation::kNone, accumulate});
      for (const int64_t rows : fewer) lin.prepare(rows);
      lin.prepare(more);
      std::vector<float> x, old;
      fill(x, static_cast<size_t>(more) * k, rng, 1.0f);
      fill(old, static_cast<size_t>(more) * n, rng, 1.0f);
      std::vector<uint16_t> xb(x.size());
      toBfloat16(x.data(), xb.data(), static_cast<int64_t>(x.size()));
      const void* input = type == GemmType::kBF16 ? static_cast<const void*>(xb.data()) : x.data();
      std::vector<float> y_more = old;
      lin.run(input, y_more.data(), more);
      bool agree = true;
      for (const int64_t rows : fewer) {
        std::vector<float> y(old.begin(), old.begin() + rows * n);
        lin.run(input, y.data(), rows);
        agree = agree && std::memcmp(y.data(), y_more.data(), y.size() * 4) == 0;
      }
      EXPECT_EQ(lin.rowsAgreeAcrossCounts(fewer, more), agree)
          << (type == GemmType::kBF16 ? "bf16" : "f32") << " accumulate " << accumulate;
    }
}

TEST(Gemm, Bf16RoundsInputs) {
  std::mt19937 rng(4);
  const int32_t k = 64, n = 16;
  const int64_t m = 4;
  std::vector<float> w, x;
  fill(w, static_cast<size_t>(k) * n, rng, 1.0f);
  fill(x, static_cast<size_t>(m) * k, rng, 1.0f);
  std::vector<uint16_t> xb(x.size()), wb(w.size());
  toBfloat16(x.data(), xb.data(), static_cast<int64_t>(x.size()));
  toBfloat16(w.data(), wb.data(), static_cast<int64_t>(w.size()));
  std::vector<float> xr(x.size()), wr(w.size());
  fromBfloat16(xb.data(), xr.data(), static_cast<int64_t>(x.size()));
  fromBfloat16(wb.data(), wr.data(), static_cast<int64_t>(w.size()));
  PackedLinear lin(w, {}, k, n, {GemmType::kBF16, GemmType::kF32});
  lin.prepare(m);
  std::vector<float> y(m * n);
  lin.run(xb.data(), y.data(), m);
  for (int64_t r = 0; r < m; ++r)
    for (int32_t o = 0; o < n; ++o) {
      double s = 0;
      for (int32_t i = 0; i < k; ++i) s += static_cast<double>(xr[r * k + i]) * wr[o * k + i];
      EXPECT_NEAR(y[r * n + o], s, 1e-4) << r << " " << o;
    }
  for (size_t i = 0; i < x.size(); ++i) EXPECT_EQ(xb[i], floatToBfloat16(x[i])) << i;
  // A NaN whose payload is only in the low bits stays a NaN.
  const uint32_t nan_bits = 0x7f800001u;
  float nan;
  std::memcpy(&nan, &nan_bits, 4);
  uint16_t nan_b = 0;
  toBfloat16(&nan, &nan_b, 1);
  float back = 0;
  fromBfloat16(&nan_b, &back, 1);
  EXPECT_TRUE(std::isnan(back));
}

}  // namespace
}  // namespace cow::nn
