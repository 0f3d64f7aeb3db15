#include "nn/clip_weights.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <deque>

#include "engine/error.hpp"

namespace cow::nn {
namespace {

namespace fs = std::filesystem;
using Shape = std::vector<int64_t>;

constexpr int32_t kHeadWidth = 64;  // CLIP's channels per attention head

std::string shapeText(const Shape& shape) {
  std::string s = "[";
  for (size_t i = 0; i < shape.size(); ++i) s += (i ? ", " : "") + std::to_string(shape[i]);
  return s + "]";
}

// Names of one layout. Blocks are `<tower block prefix><index>.<block name>`.
struct LayoutNames {
  std::string vision_blocks, text_blocks;
  std::string patch_embedding, class_embedding, vision_positional, ln_pre, ln_post, vision_proj;
  std::string token_embedding, text_positional, ln_final, text_proj;
  std::string ln1, ln2, out, fc1, fc2;
  bool projections_transposed;  // stored [width, embed] (x @ proj) rather than [embed, width]
};

LayoutNames namesOf(ClipLayout layout) {
  if (layout == ClipLayout::kHuggingFace) {
    return {"vision_model.encoder.layers.",
            "text_model.encoder.layers.",
            "vision_model.embeddings.patch_embedding.weight",
            "vision_model.embeddings.class_embedding",
            "vision_model.embeddings.position_embedding.weight",
            "vision_model.pre_layrnorm",  // sic
            "vision_model.post_layernorm",
            "visual_projection.weight",
            "text_model.embeddings.token_embedding.weight",
            "text_model.embeddings.position_embedding.weight",
            "text_model.final_layer_norm",
            "text_projection.weight",
            "layer_norm1",
            "layer_norm2",
            "self_attn.out_proj",
            "mlp.fc1",
            "mlp.fc2",
            false};
  }
  return {"visual.transformer.resblocks.",
          "transformer.resblocks.",
          "visual.conv1.weight",
          "visual.class_embedding",
          "visual.positional_embedding",
          "visual.ln_pre",
          "visual.ln_post",
          "visual.proj",
          "token_embedding.weight",
          "positional_embedding",
          "ln_final",
          "text_projection",
          "ln_1",
          "ln_2",
          "attn.out_proj",
          "mlp.c_fc",
          "mlp.c_proj",
          true};
}

// One stored tensor and where its values live in the canonical form: `count` values from
// `offset` of `values`, transposed when the file has the [in, out] orientation. Vec is
// std::vector<float> (loading) or const std::vector<float> (saving).
template <typename Vec>
struct Slot {
  std::string name;
  Shape shape;
  Vec* values;
  int64_t offset = 0;
  bool transposed = false;
};

template <typename Vec>
class SlotTable {
 public:
  SlotTable(const ClipArchitecture& a, ClipLayout layout) : a_(a), layout_(layout) {}

  template <typename W>
  std::vector<Slot<Vec>> build(W& w) {
    const LayoutNames n = namesOf(layout_);
    const int64_t vw = a_.vision_width, tw = a_.text_width, e = a_.embed_dim;
    add(n.patch_embedding, {vw, 3, a_.patch_size, a_.patch_size}, w.vision.patch_embedding);
    add(n.class_embedding, {vw}, w.vision.class_embedding);
    add(n.vision_positional, {a_.visionTokens(), vw}, w.vision.positional_embedding);
    addNorm(n.ln_pre, vw, w.vision.ln_pre);
    for (size_t i = 0; i < w.vision.blocks.size(); ++i) {
      addBlock(n, n.vision_blocks + std::to_string(i) + ".", vw, w.vision.blocks[i]);
    }
    addNorm(n.ln_post, vw, w.vision.ln_post);
    addProjection(n, n.vision_proj, vw, e, w.vision.projection);
    add(n.token_embedding, {a_.vocab_size, tw}, w.text.token_embedding);
    add(n.text_positional, {a_.context_length, tw}, w.text.positional_embedding);
    for (size_t i = 0; i < w.text.blocks.size(); ++i) {
      addBlock(n, n.text_blocks + std::to_string(i) + ".", tw, w.text.blocks[i]);
    }
    addNorm(n.ln_final, tw, w.text.ln_final);
    addProjection(n, n.text_proj, tw, e, w.text.projection);
    return std::move(slots_);
  }

 private:
  void add(std::string name, Shape shape, Vec& values, int64_t offset = 0, bool t = false) {
    slots_.push_back({std::move(name), std::move(shape), &values, offset, t});
  }
  template <typename N>
  void addNorm(const std::string& prefix, int64_t width, N& norm) {
    add(prefix + ".weight", {width}, norm.weight);
    add(prefix + ".bias", {width}, norm.bias);
  }
  template <typename L>
  void addLinear(const std::string& prefix, int64_t in, int64_t out, L& linear) {
    add(prefix + ".weight", {out, in}, linear.weight);
    add(prefix + ".bias", {out}, linear.bias);
  }
  template <typename L>
  void addProjection(const LayoutNames& n, const std::string& name, int64_t width, int64_t embed,
                     L& linear) {
    if (n.projections_transposed) {
      add(name, {width, embed}, linear.weight, 0, true);
    } else {
      add(name, {embed, width}, linear.weight);
    }
  }
  template <typename B>
  void addBlock(const LayoutNames& n, const std::string& prefix, int64_t width, B& block) {
    addNorm(prefix + n.ln1, width, block.ln1);
    if (layout_ == ClipLayout::kHuggingFace) {
      // Hugging Face keeps q, k and v apart; canonically they are the rows of one matrix.
      const char* parts[3] = {"q_proj", "k_proj", "v_proj"};
      for (int64_t p = 0; p < 3; ++p) {
        const std::string name = prefix + "self_attn." + parts[p];
        add(name + ".weight", {width, width}, block.qkv.weight, p * width * width);
        add(name + ".bias", {width}, block.qkv.bias, p * width);
      }
    } else {
      add(prefix + "attn.in_proj_weight", {3 * width, width}, block.qkv.weight);
      add(prefix + "attn.in_proj_bias", {3 * width}, block.qkv.bias);
    }
    addLinear(prefix + n.out, width, width, block.out);
    addNorm(prefix + n.ln2, width, block.ln2);
    addLinear(prefix + n.fc1, width, 4 * width, block.fc1);
    addLinear(prefix + n.fc2, 4 * width, width, block.fc2);
  }

  const ClipArchitecture& a_;
  ClipLayout layout_;
  std::vector<Slot<Vec>> slots_;
};

int64_t elementsOf(const Shape& shape) {
  int64_t n = 1;
  for (const int64_t d : shape) n *= d;
  return n;
}

void sizeNorm(LayerNormWeights& norm, int32_t width) {
  norm.weight.assign(width, 1.0f);
  norm.bias.assign(width, 0.0f);
}

void sizeLinear(LinearWeights& linear, int32_t in, int32_t out, bool bias) {
  linear.in = in;
  linear.out = out;
  linear.weight.assign(static_cast<size_t>(in) * out, 0.0f);
  linear.bias.assign(bias ? out : 0, 0.0f);
}

void sizeBlocks(std::vector<BlockWeights>& blocks, int32_t layers, int32_t width) {
  blocks.resize(layers);
  for (auto& b : blocks) {
    sizeNorm(b.ln1, width);
    sizeLinear(b.qkv, width, 3 * width, true);
    sizeLinear(b.out, width, width, true);
    sizeNorm(b.ln2, width);
    sizeLinear(b.fc1, width, 4 * width, true);
    sizeLinear(b.fc2, 4 * width, width, true);
  }
}

// Every vector at its canonical size: LayerNorms at identity, everything else zero.
ClipWeights sizedWeights(const ClipArchitecture& a) {
  ClipWeights w;
  w.architecture = a;
  const size_t vw = a.vision_width, tw = a.text_width;
  w.vision.patch_embedding.assign(vw * 3 * a.patch_size * a.patch_size, 0.0f);
  w.vision.class_embedding.assign(vw, 0.0f);
  w.vision.positional_embedding.assign(a.visionTokens() * vw, 0.0f);
  sizeNorm(w.vision.ln_pre, a.vision_width);
  sizeBlocks(w.vision.blocks, a.vision_layers, a.vision_width);
  sizeNorm(w.vision.ln_post, a.vision_width);
  sizeLinear(w.vision.projection, a.vision_width, a.embed_dim, false);
  w.text.token_embedding.assign(static_cast<size_t>(a.vocab_size) * tw, 0.0f);
  w.text.positional_embedding.assign(a.context_length * tw, 0.0f);
  sizeBlocks(w.text.blocks, a.text_layers, a.text_width);
  sizeNorm(w.text.ln_final, a.text_width);
  sizeLinear(w.text.projection, a.text_width, a.embed_dim, false);
  return w;
}

// Reads the architecture from the shapes of a few tensors.
class ArchitectureReader {
 public:
  ArchitectureReader(const SafetensorsFile& file, ClipLayout layout)
      : file_(file), where_(file.path().string()), names_(namesOf(layout)) {}

  ClipArchitecture read() {
    ClipArchitecture a;
    const Shape& conv = shapeOf(names_.patch_embedding, 4, "[width, 3, patch, patch]");
    if (conv[1] != 3 || conv[2] != conv[3] || conv[0] <= 0 || conv[2] <= 0) {
      throw Error(where_, "tensor '" + names_.patch_embedding + "' has shape " + shapeText(conv) +
                              ", expected [width, 3, patch, patch]");
    }
    a.vision_width = toInt(conv[0]);
    a.patch_size = toInt(conv[2]);
    const Shape& pos = shapeOf(names_.vision_positional, 2, "[grid * grid + 1, width]");
    const auto grid =
        static_cast<int64_t>(std::llround(std::sqrt(static_cast<double>(pos[0] - 1))));
    if (pos[0] < 2 || grid * grid + 1 != pos[0]) {
      throw Error(where_, "tensor '" + names_.vision_positional + "' has " +
                              std::to_string(pos[0]) +
                              " rows, expected a square patch grid plus the class token");
    }
    a.image_size = toInt(grid * a.patch_size);
    a.vision_layers = blockCount(names_.vision_blocks);
    a.vision_heads = heads("vision", a.vision_width);

    const Shape& tokens = shapeOf(names_.token_embedding, 2, "[vocab, width]");
    a.vocab_size = toInt(tokens[0]);
    a.text_width = toInt(tokens[1]);
    const Shape& text_pos = shapeOf(names_.text_positional, 2, "[context, width]");
    a.context_length = toInt(text_pos[0]);
    a.text_layers = blockCount(names_.text_blocks);
    a.text_heads = heads("text", a.text_width);

    const Shape& proj = shapeOf(names_.text_proj, 2, "a matrix");
    a.embed_dim = toInt(names_.projections_transposed ? proj[1] : proj[0]);
    if (a.vocab_size <= 0 || a.context_length <= 0 || a.embed_dim <= 0) {
      throw Error(where_, "the text tower has an empty vocabulary, context or projection");
    }
    return a;
  }

 private:
  const Shape& shapeOf(const std::string& name, size_t rank, const char* expected) {
    const StoredTensor* t = file_.find(name);
    if (t == nullptr) throw Error(where_, "missing tensor '" + name + "'");
    if (t->shape.size() != rank) {
      throw Error(where_, "tensor '" + name + "' has shape " + shapeText(t->shape) + ", expected " +
                              expected);
    }
    return t->shape;
  }

  int32_t toInt(int64_t v) {
    if (v > (1 << 30)) throw Error(where_, "tensor dimension " + std::to_string(v) + " is absurd");
    return static_cast<int32_t>(v);
  }

  // One more than the highest block index: a gap then shows up as a missing tensor.
  int32_t blockCount(const std::string& prefix) {
    int64_t count = 0;
    for (const auto& t : file_.tensors()) {
      if (t.name.compare(0, prefix.size(), prefix) != 0) continue;
      int64_t index = 0;
      const char* begin = t.name.data() + prefix.size();
      const char* end = t.name.data() + t.name.size();
      const auto [next, ec] = std::from_chars(begin, end, index);
      if (ec == std::errc() && next != end && *next == '.') count = std::max(count, index + 1);
    }
    if (count == 0) count = 1;  // no blocks at all: block 0 is reported missing
    return toInt(count);
  }

  int32_t heads(const char* tower, int32_t width) {
    if (width % kHeadWidth != 0) {
      throw Error(where_, std::string(tower) + " width " + std::to_string(width) +
                              " is not a multiple of CLIP's 64 channels per head");
    }
    return width / kHeadWidth;
  }

  const SafetensorsFile& file_;
  std::string where_;
  LayoutNames names_;
};

bool hasPrefix(const SafetensorsFile& file, std::string_view prefix) {
  return std::any_of(file.tensors().begin(), file.tensors().end(), [&](const StoredTensor& t) {
    return std::string_view(t.name).substr(0, prefix.size()) == prefix;
  });
}

// The logit scale is stored as a 0-d tensor (some exporters write [1]).
constexpr const char* kLogitScale = "logit_scale";

}  // namespace

const char* layoutName(ClipLayout layout) {
  return layout == ClipLayout::kHuggingFace ? "huggingface" : "openclip";
}

std::string ClipArchitecture::describe() const {
  const std::string size = vision_width == 768    ? "B"
                           : vision_width == 1024 ? "L"
                                                  : "W" + std::to_string(vision_width);
  return "ViT-" + size + "/" + std::to_string(patch_size) + " " + std::to_string(image_size) +
         " px (vision " + std::to_string(vision_width) + " x " + std::to_string(vision_layers) +
         ", text " + std::to_string(text_width) + " x " + std::to_string(text_layers) + ", embed " +
         std::to_string(embed_dim) + ")";
}

ClipArchitecture vitB32() { return ClipArchitecture{}; }

ClipArchitecture vitB16() {
  ClipArchitecture a;
  a.patch_size = 16;
  return a;
}

ClipArchitecture vitL14() {
  ClipArchitecture a;
  a.vision_width = 1024;
  a.vision_layers = 24;
  a.vision_heads = 16;
  a.patch_size = 14;
  a.text_width = 768;
  a.text_heads = 12;
  a.embed_dim = 768;
  return a;
}

ClipWeights loadClipWeights(const fs::path& path) {
  const std::string where = path.string();
  const SafetensorsFile file = SafetensorsFile::open(path);
  ClipLayout layout;
  if (hasPrefix(file, "vision_model.")) {
    layout = ClipLayout::kHuggingFace;
  } else if (hasPrefix(file, "visual.")) {
    layout = ClipLayout::kOpenClip;
  } else {
    throw Error(where,
                "neither a Hugging Face CLIPModel nor an OpenCLIP checkpoint (no vision_model.* or "
                "visual.* tensors)");
  }
  const ClipArchitecture a = ArchitectureReader(file, layout).read();

  // Validate everything first, then allocate and convert: nothing is loaded half.
  struct Planned {
    const StoredTensor* stored;
    size_t slot;
  };
  ClipWeights w = sizedWeights(a);
  const auto slots = SlotTable<std::vector<float>>(a, layout).build(w);
  std::vector<Planned> plan;
  plan.reserve(slots.size());
  auto checkFloat = [&](const StoredTensor& t) {
    if (t.dtype == DType::kOther) {
      throw Error(where, "tensor '" + t.name + "' is " + t.dtype_name +
                             ", expected a float type (F32, F16 or BF16)");
    }
  };
  for (size_t i = 0; i < slots.size(); ++i) {
    const StoredTensor* t = file.find(slots[i].name);
    if (t == nullptr) throw Error(where, "missing tensor '" + slots[i].name + "'");
    if (t->shape != slots[i].shape) {
      throw Error(where, "tensor '" + t->name + "' has shape " + shapeText(t->shape) +
                             ", expected " + shapeText(slots[i].shape));
    }
    checkFloat(*t);
    plan.push_back({t, i});
  }
  const StoredTensor* scale = file.find(kLogitScale);
  if (scale == nullptr) throw Error(where, std::string("missing tensor '") + kLogitScale + "'");
  if (!(scale->shape.empty() || scale->shape == Shape{1})) {
    throw Error(where, std::string("tensor '") + kLogitScale + "' has shape " +
                           shapeText(scale->shape) + ", expected []");
  }
  checkFloat(*scale);

  // A NaN or an infinity in a weight would make every similarity NaN, and the localizer would
  // silently never fire: refused, naming the tensor.
  const auto checkFinite = [&](const std::string& name, std::span<const float> values) {
    for (size_t i = 0; i < values.size(); ++i)
      if (!std::isfinite(values[i]))
        throw Error(where, "tensor '" + name + "' holds " +
                               (std::isnan(values[i]) ? "NaN" : "an infinity") + " (element " +
                               std::to_string(i) + ")");
  };
  std::vector<float> scratch;
  for (const Planned& p : plan) {
    const Slot<std::vector<float>>& s = slots[p.slot];
    const int64_t count = elementsOf(s.shape);
    COW_ASSERT(s.offset + count <= static_cast<int64_t>(s.values->size()));
    float* dest = s.values->data() + s.offset;
    if (!s.transposed) {
      file.readF32(*p.stored, std::span<float>(dest, count));
      checkFinite(p.stored->name, std::span<const float>(dest, count));
      continue;
    }
    // Stored [rows, cols] = [width, embed]; canonical [embed, width].
    scratch.resize(count);
    file.readF32(*p.stored, scratch);
    checkFinite(p.stored->name, scratch);
    const int64_t rows = s.shape[0], cols = s.shape[1];
    for (int64_t r = 0; r < rows; ++r) {
      for (int64_t c = 0; c < cols; ++c) dest[c * rows + r] = scratch[r * cols + c];
    }
  }
  float logit = 0.0f;
  file.readF32(*scale, std::span<float>(&logit, 1));
  checkFinite(kLogitScale, std::span<const float>(&logit, 1));
  w.logit_scale_log = logit;
  w.layout = layout;
  w.source = where;
  return w;
}

ClipWeights randomClipWeights(const ClipArchitecture& architecture, uint64_t seed) {
  ClipWeights w = sizedWeights(architecture);
  w.source = "random";
  w.logit_scale_log = std::log(100.0f);
  // splitmix64 for uniforms, Box-Muller for normals: tiny, fast and the same on every machine.
  uint64_t state = seed;
  auto next = [&state]() {
    uint64_t z = (state += 0x9e3779b97f4a7c15ull);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    return z ^ (z >> 31);
  };
  auto uniform = [&next]() {  // (0, 1]: never 0, so the log below is finite
    return (static_cast<double>(next() >> 11) + 1.0) * 0x1p-53;
  };
  auto fill = [&](std::vector<float>& v, float std_dev) {
    for (size_t i = 0; i < v.size(); i += 2) {
      const double r = std::sqrt(-2.0 * std::log(uniform()));
      const double theta = 2.0 * 3.14159265358979323846 * uniform();
      v[i] = static_cast<float>(std_dev * r * std::cos(theta));
      if (i + 1 < v.size()) v[i + 1] = static_cast<float>(std_dev * r * std::sin(theta));
    }
  };
  constexpr float kStd = 0.02f;
  auto fillLinear = [&](LinearWeights& l) {
    fill(l.weight, kStd);
    fill(l.bias, kStd);  // small but nonzero, so tests exercise the biases
  };
  auto fillBlocks = [&](std::vector<BlockWeights>& blocks) {
    for (auto& b : blocks) {
      for (LinearWeights* l : {&b.qkv, &b.out, &b.fc1, &b.fc2}) fillLinear(*l);
    }
  };
  fill(w.vision.patch_embedding, kStd);
  fill(w.vision.class_embedding, kStd);
  fill(w.vision.positional_embedding, kStd);
  fillBlocks(w.vision.blocks);
  fill(w.vision.projection.weight, kStd);
  fill(w.text.token_embedding, kStd);
  fill(w.text.positional_embedding, kStd);
  fillBlocks(w.text.blocks);
  fill(w.text.projection.weight, kStd);
  return w;
}

void saveClipWeights(const ClipWeights& weights, ClipLayout layout, DType dtype,
                     const fs::path& path) {
  COW_ASSERT(dtype != DType::kOther);
  const ClipArchitecture& a = weights.architecture;
  COW_ASSERT(static_cast<int32_t>(weights.vision.blocks.size()) == a.vision_layers);
  COW_ASSERT(static_cast<int32_t>(weights.text.blocks.size()) == a.text_layers);
  const auto slots = SlotTable<const std::vector<float>>(a, layout).build(weights);
  std::deque<std::vector<float>> transposed;  // deque: spans into it stay valid as it grows
  std::vector<TensorToWrite> tensors;
  tensors.reserve(slots.size() + 1);
  for (const auto& s : slots) {
    const int64_t count = elementsOf(s.shape);
    COW_ASSERT(s.offset + count <= static_cast<int64_t>(s.values->size()));
    std::span<const float> values(s.values->data() + s.offset, count);
    if (s.transposed) {
      // Canonical [embed, width] -> stored [width, embed].
      const int64_t rows = s.shape[0], cols = s.shape[1];
      auto& t = transposed.emplace_back(count);
      for (int64_t r = 0; r < rows; ++r) {
        for (int64_t c = 0; c < cols; ++c) t[r * cols + c] = values[c * rows + r];
      }
      values = t;
    }
    tensors.push_back({s.name, dtype, s.shape, values});
  }
  tensors.push_back({kLogitScale, dtype, {}, std::span<const float>(&weights.logit_scale_log, 1)});
  writeSafetensors(path, tensors, {{"format", "pt"}});
}

}  // namespace cow::nn
