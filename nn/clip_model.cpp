#include "nn/clip_model.hpp"

#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstring>
#include <string>
#include <vector>

#include "engine/error.hpp"
#include "engine/threads.hpp"
#include "engine/trace.hpp"
#include "nn/gemm.hpp"
#include "nn/vector_math.hpp"

namespace cow::nn {
namespace {

// Images go through the vision tower in chunks of this many, so that an image's rows meet the
// same products whatever the batch: results do not depend on the batch. The last chunk of a
// batch holds only its images where the products give their rows the same bits at the smaller
// counts (checked at load); elsewhere it is padded.
constexpr int64_t kImagesPerChunk = 4;
// Texts run with their rows (up to the end token) padded to a multiple of kTextRowStep, in groups
// of kTextsPerChunk texts of the same padded length (the last group of a length padded).
constexpr int64_t kTextRowStep = 16;
constexpr int64_t kTextsPerChunk = 4;
constexpr int32_t kHeadDim = 64;
constexpr float kLayerNormEps = 1e-5f;

#define COW_KERNEL [[gnu::target_clones("arch=x86-64-v4", "default")]]

// 16 floats as one vector (GCC's vector extension: one AVX-512 register, or four SSE ones).
using Lanes = float __attribute__((vector_size(64)));

// (By reference: a function returning a 64-byte vector has another ABI without AVX-512.)
inline void loadLanes(Lanes& v, const float* p) { std::memcpy(&v, p, sizeof(v)); }

// Sums of 16 independent lanes, combined in a fixed order: vectorizes without reassociating.
inline float laneSum(const float* acc) {
  float s8[8];
  for (int l = 0; l < 8; ++l) s8[l] = acc[l] + acc[l + 8];
  for (int l = 0; l < 4; ++l) s8[l] += s8[l + 4];
  return (s8[0] + s8[2]) + (s8[1] + s8[3]);
}

COW_KERNEL float dot(const float* a, const float* b, int64_t n) {
  float acc[16] = {};
  int64_t i = 0;
  for (; i + 16 <= n; i += 16)
    for (int l = 0; l < 16; ++l) acc[l] += a[i + l] * b[i + l];
  for (int l = 0; i < n; ++i, ++l) acc[l] += a[i] * b[i];
  return laneSum(acc);
}

COW_KERNEL void axpy(float a, const float* x, float* y, int64_t n) {
  for (int64_t i = 0; i < n; ++i) y[i] += a * x[i];
}

// exp() on a vector (expPolynomial).
COW_KERNEL void expInPlace(float* x, int64_t n) {
  for (int64_t i = 0; i < n; ++i) x[i] = expPolynomial(x[i]);
}

size_t bytesOf(GemmType type) { return type == GemmType::kBF16 ? 2 : 4; }

void storeRow(const float* in, void* out, int64_t n, GemmType type) {
  if (type == GemmType::kBF16)
    toBfloat16(in, static_cast<uint16_t*>(out), n);
  else
    std::memcpy(out, in, static_cast<size_t>(n) * 4);
}

// LayerNorm of `rows` rows of width w; out rows of `type`.
COW_KERNEL void layerNorm(const float* x, int64_t rows, int64_t w, const float* gain,
                          const float* bias, void* out, GemmType type, float* tmp) {
  for (int64_t r = 0; r < rows; ++r) {
    const float* xr = x + r * w;
    float acc[16] = {};
    int64_t i = 0;
    for (; i + 16 <= w; i += 16)
      for (int l = 0; l < 16; ++l) acc[l] += xr[i + l];
    for (int l = 0; i < w; ++i, ++l) acc[l] += xr[i];
    const float mean = laneSum(acc) / static_cast<float>(w);
    std::fill(acc, acc + 16, 0.0f);
    for (i = 0; i + 16 <= w; i += 16)
      for (int l = 0; l < 16; ++l) acc[l] += (xr[i + l] - mean) * (xr[i + l] - mean);
    for (int l = 0; i < w; ++i, ++l) acc[l] += (xr[i] - mean) * (xr[i] - mean);
    const float rstd = 1.0f / std::sqrt(laneSum(acc) / static_cast<float>(w) + kLayerNormEps);
    float* y = type == GemmType::kF32 ? static_cast<float*>(out) + r * w : tmp;
    for (i = 0; i < w; ++i) y[i] = (xr[i] - mean) * rstd * gain[i] + bias[i];
    if (type == GemmType::kBF16) toBfloat16(tmp, static_cast<uint16_t*>(out) + r * w, w);
  }
}

// One head of self-attention over `tokens` rows of qkv ([tokens, 3 width], q then k then v);
// writes the head's output columns of out ([tokens, width], `type`) and, when probs is set, the
// probabilities [tokens, tokens]. causal: row i sees columns 0..i only.
struct AttentionScratch {
  std::vector<float> kt, scores;
};

COW_KERNEL void attentionHead(const float* qkv, int64_t tokens, int64_t width, int64_t head,
                              bool causal, void* out, GemmType type, float* probs,
                              AttentionScratch& s) {
  constexpr int64_t d = kHeadDim;
  // Queries in groups of five (a ViT-B/32 image has 50 tokens): each row of k transposed and of
  // v is loaded once for five queries, and the scores of five queries are 20 registers of
  // independent multiply-adds. Each score, and each output of non-causal attention, keeps the
  // summation order of one query at a time (a causal group adds zero probabilities past a
  // query's own keys).
  constexpr int64_t kQueries = 5;
  const int64_t stride = 3 * width, padded = (tokens + 63) / 64 * 64;
  const float* q = qkv + head * d;
  const float* k = qkv + width + head * d;
  const float* v = qkv + 2 * width + head * d;
  s.kt.resize(static_cast<size_t>(d * padded));
  s.scores.resize(static_cast<size_t>(kQueries * padded));
  // k transposed (columns padded to 64 with zeros): 64 scores are then a sum of scaled rows.
  for (int64_t c = 0; c < d; ++c) {
    float* row = s.kt.data() + c * padded;
    for (int64_t j = 0; j < tokens; ++j) row[j] = k[j * stride + c];
    std::fill(row + tokens, row + padded, 0.0f);
  }
  const float scale = 1.0f / std::sqrt(static_cast<float>(d));
  for (int64_t first = 0; first < tokens; first += kQueries) {
    const int64_t count = std::min(kQueries, tokens - first);
    // Keys any query of the group sees; a query's probabilities are zero past its own keys
    // (causal) and everywhere for the padding queries past the last.
    const int64_t keys = causal ? first + count : tokens;
    float qs[kQueries][d];
    for (int64_t g = 0; g < kQueries; ++g)
      for (int64_t c = 0; c < d; ++c)
        qs[g][c] = g < count ? q[(first + g) * stride + c] * scale : 0.0f;
    for (int64_t b = 0; b < keys; b += 64) {
      float acc[kQueries][64] = {};
      for (int64_t c = 0; c < d; ++c) {
        const float* kc = s.kt.data() + c * padded + b;
        for (int64_t g = 0; g < kQueries; ++g)
          for (int l = 0; l < 64; ++l) acc[g][l] += qs[g][c] * kc[l];
      }
      for (int64_t g = 0; g < kQueries; ++g)
        std::memcpy(s.scores.data() + g * padded + b, acc[g], sizeof(acc[g]));
    }
    for (int64_t g = 0; g < kQueries; ++g) {
      const int64_t i = first + g, n = g >= count ? 0 : causal ? i + 1 : tokens;
      float* sc = s.scores.data() + g * padded;
      std::fill(sc + n, sc + keys, 0.0f);
      if (n == 0) continue;
      // The maximum in 16 lanes (a sequential max is a chain of compares): the same value.
      float lane_max[16];
      std::fill_n(lane_max, 16, sc[0]);
      int64_t j = 0;
      for (; j + 16 <= n; j += 16)
        for (int l = 0; l < 16; ++l) lane_max[l] = std::max(lane_max[l], sc[j + l]);
      for (; j < n; ++j) lane_max[0] = std::max(lane_max[0], sc[j]);
      const float m = *std::max_element(lane_max, lane_max + 16);
      for (j = 0; j < n; ++j) sc[j] -= m;
      expInPlace(sc, n);
      float acc[16] = {};
      for (j = 0; j + 16 <= n; j += 16)
        for (int l = 0; l < 16; ++l) acc[l] += sc[j + l];
      for (int l = 0; j < n; ++j, ++l) acc[l] += sc[j];
      const float inv = 1.0f / laneSum(acc);
      for (j = 0; j < n; ++j) sc[j] *= inv;
      if (probs != nullptr) {
        std::memcpy(probs + i * tokens, sc, static_cast<size_t>(n) * 4);
        std::fill(probs + i * tokens + n, probs + (i + 1) * tokens, 0.0f);
      }
    }
    // Sixteen channels at a time, the five queries' sums in registers; four rows of v per pass.
    Lanes o[kQueries][d / 16];
    for (int64_t l = 0; l < d / 16; ++l) {
      Lanes acc[kQueries] = {};
      int64_t j = 0;
      for (; j + 4 <= keys; j += 4) {
        const float* v0 = v + j * stride + 16 * l;
        Lanes a0, a1, a2, a3;
        loadLanes(a0, v0);
        loadLanes(a1, v0 + stride);
        loadLanes(a2, v0 + 2 * stride);
        loadLanes(a3, v0 + 3 * stride);
        for (int64_t g = 0; g < kQueries; ++g) {
          const float* p = s.scores.data() + g * padded + j;
          acc[g] += (p[0] * a0 + p[1] * a1) + (p[2] * a2 + p[3] * a3);
        }
      }
      for (; j < keys; ++j) {
        Lanes a;
        loadLanes(a, v + j * stride + 16 * l);
        for (int64_t g = 0; g < kQueries; ++g) acc[g] += s.scores[g * padded + j] * a;
      }
      for (int64_t g = 0; g < kQueries; ++g) o[g][l] = acc[g];
    }
    for (int64_t g = 0; g < count; ++g)
      storeRow(reinterpret_cast<const float*>(o[g]),
               static_cast<std::byte*>(out) + ((first + g) * width + head * d) * bytesOf(type), d,
               type);
  }
}

// LayerNorm backward for one vector: given x and d loss / d y, returns d loss / d x.
void layerNormBackward(const float* x, int64_t w, const float* gain, const float* dy, float* dx) {
  double mean = 0, var = 0;
  for (int64_t i = 0; i < w; ++i) mean += x[i];
  mean /= static_cast<double>(w);
  for (int64_t i = 0; i < w; ++i) var += (x[i] - mean) * (x[i] - mean);
  var /= static_cast<double>(w);
  const double rstd = 1.0 / std::sqrt(var + kLayerNormEps);
  double mean_g = 0, mean_gx = 0;
  for (int64_t i = 0; i < w; ++i) {
    const double g = static_cast<double>(dy[i]) * gain[i];
    mean_g += g;
    mean_gx += g * (x[i] - mean) * rstd;
  }
  mean_g /= static_cast<double>(w);
  mean_gx /= static_cast<double>(w);
  for (int64_t i = 0; i < w; ++i) {
    const double g = static_cast<double>(dy[i]) * gain[i];
    dx[i] = static_cast<float>(rstd * (g - mean_g - (x[i] - mean) * rstd * mean_gx));
  }
}

void layerNormOne(const float* x, int64_t w, const LayerNormWeights& ln, float* y) {
  float tmp[1];  // unused for f32 output
  layerNorm(x, 1, w, ln.weight.data(), ln.bias.data(), y, GemmType::kF32, tmp);
}

void normalize(float* v, int64_t n) {
  const float norm = std::sqrt(dot(v, v, n));
  const float inv = norm > 0 ? 1.0f / norm : 0.0f;
  for (int64_t i = 0; i < n; ++i) v[i] *= inv;
}

// ys[i] = W xs[i] for W [out, in], count vectors: each row of W is read once for all of them.
void matVecs(const std::vector<float>& weight, const float* xs, int64_t in, int64_t out, float* ys,
             int64_t count) {
  for (int64_t o = 0; o < out; ++o)
    for (int64_t i = 0; i < count; ++i)
      ys[i * out + o] = dot(weight.data() + o * in, xs + i * in, in);
}

void matVec(const std::vector<float>& weight, const float* x, int64_t in, int64_t out, float* y) {
  matVecs(weight, x, in, out, y, 1);
}

// ys[i] = W^T xs[i] for W [out, in], count vectors.
void matTVecs(const std::vector<float>& weight, const float* xs, int64_t in, int64_t out, float* ys,
              int64_t count) {
  std::fill(ys, ys + count * in, 0.0f);
  for (int64_t o = 0; o < out; ++o)
    for (int64_t i = 0; i < count; ++i)
      axpy(xs[i * out + o], weight.data() + o * in, ys + i * in, in);
}

struct Block {
  LayerNormWeights ln1, ln2;
  PackedLinear qkv, out, fc1, fc2;
};

struct Tower {
  int32_t width = 0, heads = 0;
  std::vector<Block> blocks;
};

// Per-thread buffers, grown on first use and then reused.
struct Workspace {
  std::vector<float> x, qkv, tmp, patches_out, vec, backward, mid, fin;
  std::vector<std::byte> act, hidden, patches;
  void grow(int64_t rows, int64_t width, size_t act_bytes) {
    auto at_least = [](auto& v, size_t n) {
      if (v.size() < n) v.resize(n);
    };
    at_least(x, static_cast<size_t>(rows * width));
    at_least(qkv, static_cast<size_t>(rows * width * 3));
    at_least(tmp, static_cast<size_t>(std::max<int64_t>(width * 4, 64)));
    at_least(act, static_cast<size_t>(rows * width) * act_bytes);
    at_least(hidden, static_cast<size_t>(rows * width * 4) * act_bytes);
  }
};

}  // namespace

struct ClipModel::Impl {
  ClipArchitecture arch;
  Precision precision;
  GemmType act;
  // Rows of the token and patch products of a chunk of k images (index k): padded (with zero
  // rows) to where an image's rows give the same bits at every position of the chunk
  // (rowStableCount), fixed at load.
  int64_t vision_rows[kImagesPerChunk + 1] = {}, patch_rows[kImagesPerChunk + 1] = {};
  // Whether a chunk holds only its images (the last chunk of a batch, or a batch of fewer than
  // kImagesPerChunk): every vision product gives the rows of fewer images the bits they get in a
  // full chunk, checked at load. Otherwise every chunk is padded to kImagesPerChunk images.
  bool chunks_fit_their_images = false;
  float logit_scale;
  // Vision.
  Tower vision;
  PackedLinear patch_embed;
  std::vector<float> class_embedding, vision_positional;
  LayerNormWeights ln_pre, ln_post;
  std::vector<float> vision_projection;
  BlockWeights last_block;  // f32 copy for the Grad-CAM backward (only ln2, out, fc1, fc2 used)
  // Text.
  Tower text;
  std::vector<float> token_embedding, text_positional;
  LayerNormWeights ln_final;
  std::vector<float> text_projection;

  tbb::enumerable_thread_specific<Workspace> workspaces;
  std::vector<float> attention;  // last block's probabilities of the last image call
  int64_t attention_images = 0;

  Tower buildTower(const std::vector<BlockWeights>& blocks, int32_t width, int32_t heads,
                   const std::vector<int64_t>& rows) {
    Tower t;
    t.width = width;
    t.heads = heads;
    for (const BlockWeights& b : blocks) {
      Block k;
      k.ln1 = b.ln1;
      k.ln2 = b.ln2;
      k.qkv = PackedLinear(b.qkv.weight, b.qkv.bias, width, 3 * width,
                           LinearOptions{act, GemmType::kF32, GemmActivation::kNone, false});
      k.out = PackedLinear(b.out.weight, b.out.bias, width, width,
                           LinearOptions{act, GemmType::kF32, GemmActivation::kNone, true});
      k.fc1 = PackedLinear(b.fc1.weight, b.fc1.bias, width, 4 * width,
                           LinearOptions{act, act, GemmActivation::kQuickGelu, false});
      k.fc2 = PackedLinear(b.fc2.weight, b.fc2.bias, 4 * width, width,
                           LinearOptions{act, GemmType::kF32, GemmActivation::kNone, true});
      for (PackedLinear* linear : {&k.qkv, &k.out, &k.fc1, &k.fc2}) {
        for (int64_t r : rows) linear->prepare(r);
        linear->releaseSource();
      }
      t.blocks.push_back(std::move(k));
    }
    return t;
  }

  template <typename F>
  void forEachLinear(F&& f) const {
    for (const Tower* t : {&vision, &text})
      for (const Block& b : t->blocks)
        for (const PackedLinear* linear : {&b.qkv, &b.out, &b.fc1, &b.fc2}) f(*linear);
    f(patch_embed);
  }

  // The blocks over rows of x (images of `tokens` rows each, `groups` of them); probs, when set,
  // receives the final block's attention [groups, heads, tokens, tokens].
  // share: other threads would idle meanwhile (the products share their rows with them).
  void runBlocks(const Tower& t, Workspace& ws, int64_t groups, int64_t tokens, int64_t rows,
                 bool causal, bool share, float* probs, float* mid_cls) {
    const int64_t w = t.width;
    const size_t ab = bytesOf(act);
    for (size_t l = 0; l < t.blocks.size(); ++l) {
      const Block& b = t.blocks[l];
      const bool last = l + 1 == t.blocks.size();
      layerNorm(ws.x.data(), rows, w, b.ln1.weight.data(), b.ln1.bias.data(), ws.act.data(), act,
                ws.tmp.data());
      b.qkv.run(ws.act.data(), ws.qkv.data(), rows, share);
      // Heads in parallel (isolated: a waiting thread must not start another chunk on this
      // thread's workspace); each head is computed the same way wherever it runs.
      tbb::this_task_arena::isolate([&] {
        tbb::parallel_for(
            int64_t{0}, groups * t.heads, traced([&](int64_t gh) {
              thread_local AttentionScratch scratch;
              const int64_t g = gh / t.heads, h = gh % t.heads;
              attentionHead(
                  ws.qkv.data() + g * tokens * 3 * w, tokens, w, h, causal,
                  ws.act.data() + static_cast<size_t>(g * tokens * w) * ab, act,
                  last && probs != nullptr ? probs + (g * t.heads + h) * tokens * tokens : nullptr,
                  scratch);
            }));
      });
      b.out.run(ws.act.data(), ws.x.data(), rows, share);
      if (last && mid_cls != nullptr)
        for (int64_t g = 0; g < groups; ++g)
          std::memcpy(mid_cls + g * w, ws.x.data() + g * tokens * w, static_cast<size_t>(w) * 4);
      layerNorm(ws.x.data(), rows, w, b.ln2.weight.data(), b.ln2.bias.data(), ws.act.data(), act,
                ws.tmp.data());
      b.fc1.run(ws.act.data(), ws.hidden.data(), rows, share);
      b.fc2.run(ws.hidden.data(), ws.x.data(), rows, share);
    }
  }

  // Forward of one chunk of images (pixels of `count` <= kImagesPerChunk images, the rest
  // padded unless chunks fit their images); features and, for Grad-CAM, everything the backward
  // needs stay in the workspace.
  void visionChunk(Workspace& ws, const float* pixels, int64_t count, bool share, float* features,
                   float* probs, float* mid_cls, float* final_cls) {
    const int64_t s = arch.image_size, p = arch.patch_size, grid = arch.grid(),
                  tokens = arch.visionTokens(), w = arch.vision_width;
    const int64_t images = chunks_fit_their_images ? count : kImagesPerChunk;
    const int64_t rows = vision_rows[images], patch_rows = this->patch_rows[images];
    const int64_t patch_in = 3 * p * p;
    const size_t ab = bytesOf(act);
    ws.grow(rows, std::max<int64_t>(w, arch.text_width), ab);
    if (ws.patches.size() < static_cast<size_t>(patch_rows * patch_in) * ab)
      ws.patches.resize(static_cast<size_t>(patch_rows * patch_in) * ab);
    if (ws.patches_out.size() < static_cast<size_t>(patch_rows * w))
      ws.patches_out.resize(static_cast<size_t>(patch_rows * w));
    // Patches as rows of [3, p, p], the conv weight's order.
    std::vector<float>& row = ws.vec;
    row.resize(static_cast<size_t>(patch_in));
    for (int64_t i = 0; i < images; ++i)
      for (int64_t gy = 0; gy < grid; ++gy)
        for (int64_t gx = 0; gx < grid; ++gx) {
          if (i < count) {
            const float* img = pixels + i * 3 * s * s;
            for (int64_t c = 0; c < 3; ++c)
              for (int64_t y = 0; y < p; ++y)
                std::memcpy(row.data() + (c * p + y) * p, img + (c * s + gy * p + y) * s + gx * p,
                            static_cast<size_t>(p) * 4);
          } else {
            std::fill(row.begin(), row.end(), 0.0f);
          }
          const int64_t r = (i * grid + gy) * grid + gx;
          storeRow(row.data(), ws.patches.data() + static_cast<size_t>(r * patch_in) * ab, patch_in,
                   act);
        }
    std::fill(row.begin(), row.end(), 0.0f);
    for (int64_t r = images * grid * grid; r < patch_rows; ++r)
      storeRow(row.data(), ws.patches.data() + static_cast<size_t>(r * patch_in) * ab, patch_in,
               act);
    patch_embed.run(ws.patches.data(), ws.patches_out.data(), patch_rows, share);
    std::fill(ws.x.begin() + images * tokens * w, ws.x.begin() + rows * w, 0.0f);
    for (int64_t i = 0; i < images; ++i) {
      float* xi = ws.x.data() + i * tokens * w;
      for (int64_t c = 0; c < w; ++c) xi[c] = class_embedding[c] + vision_positional[c];
      for (int64_t t = 1; t < tokens; ++t) {
        const float* pe = ws.patches_out.data() + (i * grid * grid + t - 1) * w;
        for (int64_t c = 0; c < w; ++c) xi[t * w + c] = pe[c] + vision_positional[t * w + c];
      }
    }
    layerNorm(ws.x.data(), rows, w, ln_pre.weight.data(), ln_pre.bias.data(), ws.x.data(),
              GemmType::kF32, ws.tmp.data());
    runBlocks(vision, ws, images, tokens, rows, false, share, probs, mid_cls);
    std::vector<float>& z = ws.vec;
    z.resize(static_cast<size_t>(std::max(patch_in, w)));
    for (int64_t i = 0; i < count; ++i) {
      const float* cls = ws.x.data() + i * tokens * w;
      if (final_cls != nullptr) std::memcpy(final_cls + i * w, cls, static_cast<size_t>(w) * 4);
      layerNormOne(cls, w, ln_post, z.data());
      float* f = features + i * arch.embed_dim;
      matVec(vision_projection, z.data(), w, arch.embed_dim, f);
      normalize(f, arch.embed_dim);
    }
  }

  // Grad-CAM backward for the `count` images of a chunk, from the final block's class-token
  // states (mid: after attention, fin: after the MLP, [count, width]), the block's attention
  // probabilities ([count, heads, T, T]) and qkv rows ([count, T, 3 width]). The matrix-vector
  // products run over all images at once so that each weight row is read once per chunk.
  void gradCamChunk(Workspace& ws, int64_t count, const float* mid, const float* fin,
                    const float* probs, const float* qkv, const float* features, const float* text,
                    float* relevance, float* scores) {
    const int64_t w = arch.vision_width, e = arch.embed_dim, tokens = arch.visionTokens(),
                  heads = arch.vision_heads, hw = 4 * w;
    const float scale = 100.0f;  // the header's score, whatever the stored scale
    std::vector<float>& buf = ws.backward;
    const int64_t per = 7 * w + 2 * e + 2 * hw;
    if (buf.size() < static_cast<size_t>(count * per)) buf.resize(static_cast<size_t>(count * per));
    float* z = buf.data();  // [count, w] each, then [count, e], [count, 4 w]
    float *dz = z + count * w, *dfin = dz + count * w, *u = dfin + count * w, *du = u + count * w,
          *dmid = du + count * w, *dattn = dmid + count * w, *f = dattn + count * w,
          *df = f + count * e, *h = df + count * e, *dh = h + count * hw;
    const BlockWeights& b = last_block;
    for (int64_t i = 0; i < count; ++i) {
      layerNormOne(fin + i * w, w, ln_post, z + i * w);
      layerNormOne(mid + i * w, w, b.ln2, u + i * w);
    }
    matVecs(vision_projection, z, w, e, f, count);
    for (int64_t i = 0; i < count; ++i) {
      const float* n = features + i * e;
      const float* t = text + i * e;
      const float nt = dot(n, t, e);
      scores[i] = scale * nt;
      // d score / d f = scale (t - n <n, t>) / |f|, through the L2 normalization.
      const float norm = std::sqrt(dot(f + i * e, f + i * e, e));
      for (int64_t c = 0; c < e; ++c) df[i * e + c] = scale * (t[c] - n[c] * nt) / norm;
    }
    matTVecs(vision_projection, df, w, e, dz, count);
    for (int64_t i = 0; i < count; ++i)
      layerNormBackward(fin + i * w, w, ln_post.weight.data(), dz + i * w, dfin + i * w);
    // The class token's MLP: fin = mid + fc2(quick_gelu(fc1(ln2(mid)))).
    matVecs(b.fc1.weight, u, w, hw, h, count);
    matTVecs(b.fc2.weight, dfin, hw, w, dh, count);
    for (int64_t i = 0; i < count; ++i)
      for (int64_t j = 0; j < hw; ++j) {
        const float x = h[i * hw + j] + b.fc1.bias[j];
        const float s = 1.0f / (1.0f + std::exp(-1.702f * x));
        dh[i * hw + j] *= s + 1.702f * x * s * (1.0f - s);
      }
    matTVecs(b.fc1.weight, dh, w, hw, du, count);
    for (int64_t i = 0; i < count; ++i) {
      layerNormBackward(mid + i * w, w, b.ln2.weight.data(), du + i * w, dmid + i * w);
      for (int64_t c = 0; c < w; ++c) dmid[i * w + c] += dfin[i * w + c];
    }
    // mid = x + out(attention): the class token's attention-output gradient, per head g_h;
    // d score / d A_h[cls, j] = <g_h, v_h[j]>, and rows other than the class token get none.
    matTVecs(b.out.weight, dmid, w, w, dattn, count);
    const int64_t stride = 3 * w;
    for (int64_t i = 0; i < count; ++i) {
      const float* qi = qkv + i * tokens * stride;
      const float* pi = probs + i * heads * tokens * tokens;
      for (int64_t j = 1; j < tokens; ++j) {
        float sum = 0;
        for (int64_t hd = 0; hd < heads; ++hd) {
          const float grad =
              dot(dattn + i * w + hd * kHeadDim, qi + j * stride + 2 * w + hd * kHeadDim, kHeadDim);
          sum += std::max(grad * pi[hd * tokens * tokens + j], 0.0f);
        }
        relevance[i * (tokens - 1) + j - 1] = sum / static_cast<float>(heads);
      }
    }
  }

  // Runs task(workspace, i, share) for i in [0, count), each on one thread with its workspace,
  // taken in order as threads free up. share is set for the last tasks, which run while other
  // threads run out of work: their products share rows with those threads (the same bits). With
  // a lighter last task, the one before each thread's last shares too: the thread that draws
  // the light one would idle beside it.
  template <typename Task>
  void forEachTask(int64_t count, bool last_is_lighter, Task&& task) {
    const int64_t threads = currentThreadLimit();
    const int64_t sharing = threads == 1 ? 0 : last_is_lighter ? threads : threads - 1;
    std::atomic<int64_t> next{0};
    tbb::parallel_for(int64_t{0}, std::min(count, threads), traced([&](int64_t) {
                        Workspace& ws = workspaces.local();
                        for (int64_t i = next++; i < count; i = next++)
                          task(ws, i, count - i <= sharing);
                      }));
  }

  void images(std::span<const float> pixels, int64_t n, std::span<float> features,
              const float* text, float* relevance, float* scores) {
    const int64_t s = arch.image_size, e = arch.embed_dim, tokens = arch.visionTokens(),
                  heads = arch.vision_heads, w = arch.vision_width, grid = arch.grid();
    if (n < 0) throw Error("images", "negative image count " + std::to_string(n));
    if (pixels.size() != static_cast<size_t>(n * 3 * s * s))
      throw Error("pixels", "expected " + std::to_string(n) + " x 3 x " + std::to_string(s) +
                                " x " + std::to_string(s) + " values, got " +
                                std::to_string(pixels.size()));
    if (features.size() != static_cast<size_t>(n * e))
      throw Error("features", "expected " + std::to_string(n * e) + " values, got " +
                                  std::to_string(features.size()));
    const int64_t per_image = heads * tokens * tokens;
    const int64_t chunks = (n + kImagesPerChunk - 1) / kImagesPerChunk;
    // The final block writes its probabilities here directly, the padding images of the last
    // chunk included.
    if (attention.size() < static_cast<size_t>(chunks * kImagesPerChunk * per_image))
      attention.resize(static_cast<size_t>(chunks * kImagesPerChunk * per_image));
    attention_images = n;
    const bool lighter_last = chunks_fit_their_images && n % kImagesPerChunk != 0;
    forEachTask(chunks, lighter_last, [&](Workspace& ws, int64_t c, bool share) {
      std::vector<float>&mid = ws.mid, &fin = ws.fin;
      mid.resize(static_cast<size_t>(kImagesPerChunk * w));
      fin.resize(static_cast<size_t>(kImagesPerChunk * w));
      const int64_t first = c * kImagesPerChunk;
      const int64_t count = std::min(kImagesPerChunk, n - first);
      float* probs = attention.data() + first * per_image;
      visionChunk(ws, pixels.data() + first * 3 * s * s, count, share, features.data() + first * e,
                  probs, mid.data(), fin.data());
      if (text == nullptr) return;
      gradCamChunk(ws, count, mid.data(), fin.data(), probs, ws.qkv.data(),
                   features.data() + first * e, text + first * e, relevance + first * grid * grid,
                   scores + first);
    });
  }

  void texts(std::span<const int32_t> tokens, int64_t n, std::span<float> features) {
    const int64_t ctx = arch.context_length, w = arch.text_width, e = arch.embed_dim;
    if (n < 0) throw Error("texts", "negative text count " + std::to_string(n));
    if (tokens.size() != static_cast<size_t>(n * ctx))
      throw Error("tokens", "expected " + std::to_string(n) + " x " + std::to_string(ctx) +
                                " ids, got " + std::to_string(tokens.size()));
    if (features.size() != static_cast<size_t>(n * e))
      throw Error("features", "expected " + std::to_string(n * e) + " values, got " +
                                  std::to_string(features.size()));
    for (size_t i = 0; i < tokens.size(); ++i)
      if (tokens[i] < 0 || tokens[i] >= arch.vocab_size)
        throw Error("tokens", "id " + std::to_string(tokens[i]) + " at " + std::to_string(i) +
                                  " is outside the vocabulary of " +
                                  std::to_string(arch.vocab_size));
    // Texts grouped by padded length, kTextsPerChunk to a product: each group's shape depends
    // only on that length, so a text's result does not depend on the other texts.
    auto rowsOf = [](int64_t len) {
      return (len + kTextRowStep - 1) / kTextRowStep * kTextRowStep;
    };
    std::vector<int64_t> ends(static_cast<size_t>(n));
    std::vector<std::vector<int64_t>> by_rows(static_cast<size_t>(rowsOf(ctx) / kTextRowStep + 1));
    for (int64_t t = 0; t < n; ++t) {
      const int32_t* ids = tokens.data() + t * ctx;
      ends[t] = std::max_element(ids, ids + ctx) - ids;  // the first largest id: the end token
      by_rows[rowsOf(ends[t] + 1) / kTextRowStep].push_back(t);
    }
    struct Group {
      int64_t rows = 0, first = 0, count = 0;  // into order
    };
    std::vector<int64_t> order;
    std::vector<Group> groups;
    for (size_t b = 0; b < by_rows.size(); ++b)
      for (size_t i = 0; i < by_rows[b].size(); i += kTextsPerChunk) {
        const int64_t count = std::min<int64_t>(kTextsPerChunk, by_rows[b].size() - i);
        groups.push_back(
            {static_cast<int64_t>(b) * kTextRowStep, static_cast<int64_t>(order.size()), count});
        order.insert(order.end(), by_rows[b].begin() + i, by_rows[b].begin() + i + count);
      }
    forEachTask(
        static_cast<int64_t>(groups.size()), false, [&](Workspace& ws, int64_t gi, bool share) {
          ws.grow(kTextsPerChunk * rowsOf(ctx), std::max<int64_t>(w, arch.vision_width),
                  bytesOf(act));
          const Group& g = groups[gi];
          for (int64_t k = 0; k < kTextsPerChunk; ++k) {
            const int32_t* ids = k < g.count ? tokens.data() + order[g.first + k] * ctx : nullptr;
            const int64_t len = ids != nullptr ? ends[order[g.first + k]] + 1 : 0;
            for (int64_t r = 0; r < g.rows; ++r) {
              float* xr = ws.x.data() + (k * g.rows + r) * w;
              if (r < len) {
                const float* te = token_embedding.data() + static_cast<int64_t>(ids[r]) * w;
                for (int64_t c = 0; c < w; ++c) xr[c] = te[c] + text_positional[r * w + c];
              } else {
                std::fill(xr, xr + w, 0.0f);
              }
            }
          }
          // The padding rows never reach the real ones: attention is causal.
          runBlocks(text, ws, kTextsPerChunk, g.rows, kTextsPerChunk * g.rows, true, share, nullptr,
                    nullptr);
          std::vector<float>& z = ws.vec;
          z.resize(static_cast<size_t>(w));
          for (int64_t k = 0; k < g.count; ++k) {
            const int64_t t = order[g.first + k];
            layerNormOne(ws.x.data() + (k * g.rows + ends[t]) * w, w, ln_final, z.data());
            float* f = features.data() + t * e;
            matVec(text_projection, z.data(), w, e, f);
            normalize(f, e);
          }
        });
  }
};

ClipModel::ClipModel(const ClipWeights& weights, ClipModelOptions options)
    : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  const ClipArchitecture& a = weights.architecture;
  m.arch = a;
  m.precision = options.precision;
  m.act = options.precision == Precision::kBF16 ? GemmType::kBF16 : GemmType::kF32;
  m.logit_scale = std::exp(weights.logit_scale_log);
  if (a.vision_width != a.vision_heads * kHeadDim || a.text_width != a.text_heads * kHeadDim)
    throw Error(weights.source, "heads must have " + std::to_string(kHeadDim) + " channels");
  if (weights.vision.blocks.empty()) throw Error(weights.source, "the vision tower has no blocks");
  const int64_t tokens = a.visionTokens();
  std::vector<int64_t> fewer_rows, fewer_patch_rows;  // of chunks of 1 .. kImagesPerChunk - 1
  for (int64_t k = 1; k <= kImagesPerChunk; ++k) {
    m.vision_rows[k] = rowStableCount(k * tokens, m.act);
    m.patch_rows[k] = rowStableCount(k * a.grid() * a.grid(), m.act);
    if (k < kImagesPerChunk) {
      fewer_rows.push_back(m.vision_rows[k]);
      fewer_patch_rows.push_back(m.patch_rows[k]);
    }
  }
  std::vector<int64_t> all_rows = fewer_rows;
  all_rows.push_back(m.vision_rows[kImagesPerChunk]);
  m.vision = m.buildTower(weights.vision.blocks, a.vision_width, a.vision_heads, all_rows);
  const int32_t patch_in = 3 * a.patch_size * a.patch_size;
  m.patch_embed = PackedLinear(weights.vision.patch_embedding, {}, patch_in, a.vision_width,
                               LinearOptions{m.act, GemmType::kF32});
  for (int64_t k = 1; k <= kImagesPerChunk; ++k) m.patch_embed.prepare(m.patch_rows[k]);
  m.patch_embed.releaseSource();
  m.chunks_fit_their_images =
      m.patch_embed.rowsAgreeAcrossCounts(fewer_patch_rows, m.patch_rows[kImagesPerChunk]);
  for (const Block& b : m.vision.blocks)
    for (const PackedLinear* linear : {&b.qkv, &b.out, &b.fc1, &b.fc2})
      m.chunks_fit_their_images =
          m.chunks_fit_their_images &&
          linear->rowsAgreeAcrossCounts(fewer_rows, m.vision_rows[kImagesPerChunk]);
  m.class_embedding = weights.vision.class_embedding;
  m.vision_positional = weights.vision.positional_embedding;
  m.ln_pre = weights.vision.ln_pre;
  m.ln_post = weights.vision.ln_post;
  m.vision_projection = weights.vision.projection.weight;
  m.last_block = weights.vision.blocks.back();
  m.last_block.qkv = {};
  std::vector<int64_t> text_rows;
  for (int64_t r = kTextRowStep; r < a.context_length + kTextRowStep; r += kTextRowStep)
    text_rows.push_back(kTextsPerChunk * r);
  m.text = m.buildTower(weights.text.blocks, a.text_width, a.text_heads, text_rows);
  m.token_embedding = weights.text.token_embedding;
  m.text_positional = weights.text.positional_embedding;
  // Padding rows past the context read positional rows that do not exist: give them zeros.
  m.text_positional.resize(static_cast<size_t>(text_rows.back() / kTextsPerChunk * a.text_width),
                           0.0f);
  m.ln_final = weights.text.ln_final;
  m.text_projection = weights.text.projection.weight;
}

ClipModel::~ClipModel() = default;

const ClipArchitecture& ClipModel::architecture() const { return impl_->arch; }
float ClipModel::logitScale() const { return impl_->logit_scale; }
Precision ClipModel::precision() const { return impl_->precision; }

int32_t ClipModel::linearLayers() const {
  int32_t n = 0;
  impl_->forEachLinear([&](const PackedLinear&) { ++n; });
  return n;
}

bool ClipModel::padsChunks() const { return !impl_->chunks_fit_their_images; }

int32_t ClipModel::bf16EmulatedLayers() const {
  int32_t n = 0;
  impl_->forEachLinear([&](const PackedLinear& linear) { n += linear.emulatesBf16(); });
  return n;
}

void ClipModel::encodeImages(std::span<const float> pixels, int64_t n, std::span<float> features) {
  impl_->images(pixels, n, features, nullptr, nullptr, nullptr);
}

void ClipModel::gradCam(std::span<const float> pixels, int64_t n,
                        std::span<const float> text_features, std::span<float> relevance,
                        std::span<float> scores, std::span<float> features) {
  const ClipArchitecture& a = impl_->arch;
  const int64_t cells = static_cast<int64_t>(a.grid()) * a.grid();
  if (text_features.size() != static_cast<size_t>(n * a.embed_dim))
    throw Error("text_features", "expected " + std::to_string(n * a.embed_dim) + " values, got " +
                                     std::to_string(text_features.size()));
  if (relevance.size() != static_cast<size_t>(n * cells))
    throw Error("relevance", "expected " + std::to_string(n * cells) + " values, got " +
                                 std::to_string(relevance.size()));
  if (scores.size() != static_cast<size_t>(n))
    throw Error("scores",
                "expected " + std::to_string(n) + " values, got " + std::to_string(scores.size()));
  impl_->images(pixels, n, features, text_features.data(), relevance.data(), scores.data());
}

void ClipModel::encodeText(std::span<const int32_t> tokens, int64_t n, std::span<float> features) {
  impl_->texts(tokens, n, features);
}

std::span<const float> ClipModel::lastAttention() const {
  const ClipArchitecture& a = impl_->arch;
  const int64_t t = a.visionTokens();
  return {impl_->attention.data(),
          static_cast<size_t>(impl_->attention_images * a.vision_heads * t * t)};
}

}  // namespace cow::nn
