// CLIP weights in one canonical in-memory form, whichever layout they were stored in.
// Two layouts load: Hugging Face `CLIPModel` (vision_model.encoder.layers.N.self_attn.q_proj...,
// visual_projection.weight, text_model..., logit_scale) and OpenCLIP / OpenAI
// (visual.transformer.resblocks.N.attn.in_proj_weight, visual.proj, token_embedding.weight,
// ln_final, text_projection). The architecture is read from the tensors' shapes; heads follow
// CLIP's convention of 64 channels per head. Every tensor's dtype and shape is validated against
// that architecture before anything is returned: nothing is loaded half.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "nn/safetensors.hpp"

namespace cow::nn {

enum class ClipLayout : int32_t { kHuggingFace, kOpenClip };
const char* layoutName(ClipLayout layout);  // "huggingface" / "openclip"

struct ClipArchitecture {
  // Vision tower (ViT).
  int32_t vision_width = 768;
  int32_t vision_layers = 12;
  int32_t vision_heads = 12;
  int32_t patch_size = 32;
  int32_t image_size = 224;
  // Text tower.
  int32_t text_width = 512;
  int32_t text_layers = 12;
  int32_t text_heads = 8;
  int32_t context_length = 77;
  int32_t vocab_size = 49408;
  // Joint embedding.
  int32_t embed_dim = 512;

  int32_t grid() const { return image_size / patch_size; }      // 7 for B/32 at 224
  int32_t visionTokens() const { return grid() * grid() + 1; }  // class token first
  std::string describe()
      const;  // e.g. "ViT-B/32 224 px (vision 768 x 12, text 512 x 12, embed 512)"
};

// Known shapes, for benchmarks and random models.
ClipArchitecture vitB32();
ClipArchitecture vitB16();
ClipArchitecture vitL14();

struct LayerNormWeights {
  std::vector<float> weight, bias;  // [width]
};

// y = x W^T + b, as torch.nn.Linear: weight [out, in] row-major; bias [out] or empty.
struct LinearWeights {
  int32_t in = 0, out = 0;
  std::vector<float> weight;
  std::vector<float> bias;
};

// A pre-LN transformer block: x += attn(ln1(x)); x += fc2(quick_gelu(fc1(ln2(x)))).
struct BlockWeights {
  LayerNormWeights ln1;
  LinearWeights qkv;  // [3 * width, width]: the q rows, then k, then v (OpenCLIP's in_proj order)
  LinearWeights out;  // [width, width]
  LayerNormWeights ln2;
  LinearWeights fc1;  // [4 * width, width]
  LinearWeights fc2;  // [width, 4 * width]
};

struct VisionWeights {
  std::vector<float> patch_embedding;       // conv weight [width, 3, patch, patch], no bias
  std::vector<float> class_embedding;       // [width]
  std::vector<float> positional_embedding;  // [grid * grid + 1, width]
  LayerNormWeights ln_pre;
  std::vector<BlockWeights> blocks;
  LayerNormWeights ln_post;
  LinearWeights projection;  // [embed_dim, width], no bias
};

struct TextWeights {
  std::vector<float> token_embedding;       // [vocab_size, width]
  std::vector<float> positional_embedding;  // [context_length, width]
  std::vector<BlockWeights> blocks;
  LayerNormWeights ln_final;
  LinearWeights projection;  // [embed_dim, width], no bias
};

struct ClipWeights {
  ClipArchitecture architecture;
  VisionWeights vision;
  TextWeights text;
  float logit_scale_log = 4.6052f;  // the stored parameter; the scale is exp() of it (100)
  ClipLayout layout = ClipLayout::kHuggingFace;  // what the file used
  std::string source;                            // the file, for messages
};

// Throws cow::Error(path, ...) naming the missing or mis-shaped tensor, or saying that the layout
// is neither of the two known ones.
ClipWeights loadClipWeights(const std::filesystem::path& path);

// Deterministic random weights of the given shape (for benchmarks and tests): N(0, 0.02)
// matrices and biases, unit LayerNorm gains. Same seed, same weights.
ClipWeights randomClipWeights(const ClipArchitecture& architecture, uint64_t seed);

// Writes weights in either layout, each tensor rounded to `dtype`.
void saveClipWeights(const ClipWeights& weights, ClipLayout layout, DType dtype,
                     const std::filesystem::path& path);

}  // namespace cow::nn
