// A frozen CLIP model: the image and text encoders, batched, and the hand-written Grad-CAM
// backward of the final vision block. All matrix products go through the GEMM backend
// (nn/gemm.hpp) with weights packed once; the workspace grows to the largest batch seen
// and is then reused (no allocation per call after warm-up). Results of one image or one text do
// not depend on the batch it is in or on the thread count: byte-identical.
// Not thread-safe: one caller at a time (calls are parallel inside).
#pragma once

#include <cstdint>
#include <memory>
#include <span>

#include "nn/clip_weights.hpp"

namespace cow::nn {

enum class Precision : int32_t {
  kF32,
  kBF16
};  // bf16: GEMM inputs rounded to bf16, f32 accumulation

struct ClipModelOptions {
  Precision precision = Precision::kF32;
};

class ClipModel {
 public:
  explicit ClipModel(const ClipWeights& weights, ClipModelOptions options = {});
  ~ClipModel();
  ClipModel(const ClipModel&) = delete;
  ClipModel& operator=(const ClipModel&) = delete;

  const ClipArchitecture& architecture() const;
  int32_t imageSize() const { return architecture().image_size; }
  int32_t embedDim() const { return architecture().embed_dim; }
  float logitScale() const;  // exp(logit_scale), 100 for the released models
  Precision precision() const;
  // The linear layers (both towers and the patch embedding), and those of them that multiply
  // bf16 values in f32 (PackedLinear::emulatesBf16; none with f32).
  int32_t linearLayers() const;
  int32_t bf16EmulatedLayers() const;
  // Whether images go through in chunks of 4 padded with blank images (a batch of 1 then costs
  // 4): only where this CPU's kernels give the rows of a smaller chunk other bits than a full
  // chunk's (checked at load).
  bool padsChunks() const;

  // pixels: n preprocessed images [n, 3, S, S] (nn/image_preprocess.hpp); writes
  // features [n, embed_dim], L2-normalized.
  void encodeImages(std::span<const float> pixels, int64_t n, std::span<float> features);

  // Grad-CAM for ViT (Chefer et al.), final block only, as CoW: for image i and the
  // L2-normalized text feature text_features[i] ([n, embed_dim]), score_i = 100 <img_i, txt_i>;
  // cam = mean over heads of clamp(d score / d A * A, 0) with A the final block's attention
  // probabilities; relevance_i = (I + cam)[class token, patch tokens] -> [n, grid * grid],
  // row-major over the patch grid (row 0 = top). Also writes the image features ([n, embed_dim])
  // and scores.
  void gradCam(std::span<const float> pixels, int64_t n, std::span<const float> text_features,
               std::span<float> relevance, std::span<float> scores, std::span<float> features);

  // tokens: [n, context_length] ids (start, BPE ids, end, zero padding; tokenizer.hpp); writes
  // features [n, embed_dim] at the end token, projected and L2-normalized.
  void encodeText(std::span<const int32_t> tokens, int64_t n, std::span<float> features);

  // The final vision block's attention probabilities from the last encodeImages / gradCam call,
  // [n, heads, tokens, tokens]; for tests against the reference.
  std::span<const float> lastAttention() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace cow::nn
