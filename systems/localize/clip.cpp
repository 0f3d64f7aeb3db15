#include "systems/localize/clip.hpp"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstring>

#include "components/episode.hpp"
#include "components/goal.hpp"
#include "components/observation.hpp"
#include "components/saliency.hpp"
#include "engine/error.hpp"
#include "engine/trace.hpp"
#include "nn/image_preprocess.hpp"
#include "systems/clip_features.hpp"

namespace cow {
namespace {

// Images per encoder call: bounds the pixel and activation buffers (a tick of 256 slots asks
// k-Patch for 2304 crops) while keeping the GEMMs large.
constexpr int64_t kImagesPerCall = 64;
constexpr int32_t kNinths = 9;

constexpr std::string_view kMethodNames[] = {"clip-gradcam", "clip-patch", "clip-lang"};

// The goal's ninth of the frame, row-major from the top left.
nn::PixelRect ninth(int32_t k, int32_t width, int32_t height) {
  const int32_t row = k / 3, col = k % 3;
  const int32_t x0 = col * width / 3, x1 = (col + 1) * width / 3;
  const int32_t y0 = row * height / 3, y1 = (row + 1) * height / 3;
  return {x0, y0, x1 - x0, y1 - y0};
}

void fillRect(std::span<float> map, int32_t width, nn::PixelRect r, float value) {
  for (int32_t y = r.y; y < r.y + r.height; ++y)
    std::fill_n(map.begin() + static_cast<ptrdiff_t>(y) * width + r.x, r.width, value);
}

float dot(const float* a, const float* b, int32_t n) {
  float s = 0;
  for (int32_t i = 0; i < n; ++i) s += a[i] * b[i];
  return s;
}

// Softmax of logits in place; returns the index of the largest (the first, on ties).
int32_t softmax(std::span<float> v) {
  const int32_t best = static_cast<int32_t>(std::max_element(v.begin(), v.end()) - v.begin());
  const float top = v[static_cast<size_t>(best)];
  float sum = 0;
  for (float& x : v) sum += (x = std::exp(x - top));
  for (float& x : v) x /= sum;
  return best;
}

template <typename T>
void grow(std::vector<T>& v, size_t n) {
  if (v.size() < n) v.resize(n);
}

}  // namespace

void relevanceToFrame(std::span<const float> grid, int32_t g, int32_t width, int32_t height,
                      float scale, std::span<float> out) {
  COW_ASSERT(grid.size() == static_cast<size_t>(g) * static_cast<size_t>(g));
  COW_ASSERT(out.size() == static_cast<size_t>(width) * static_cast<size_t>(height));
  std::fill(out.begin(), out.end(), 0.0f);
  const int32_t side = std::min(width, height);
  const int32_t x0 = (width - side) / 2, y0 = (height - side) / 2;
  const float step = static_cast<float>(g) / static_cast<float>(side);
  auto source = [&](int32_t i, int32_t& lo, int32_t& hi, float& w) {
    const float s = std::max(0.0f, (static_cast<float>(i) + 0.5f) * step - 0.5f);
    lo = std::min(static_cast<int32_t>(s), g - 1);
    hi = std::min(lo + 1, g - 1);
    w = s - static_cast<float>(lo);
  };
  for (int32_t y = 0; y < side; ++y) {
    int32_t ylo, yhi;
    float wy;
    source(y, ylo, yhi, wy);
    for (int32_t x = 0; x < side; ++x) {
      int32_t xlo, xhi;
      float wx;
      source(x, xlo, xhi, wx);
      const float top = grid[ylo * g + xlo] * (1 - wx) + grid[ylo * g + xhi] * wx;
      const float bottom = grid[yhi * g + xlo] * (1 - wx) + grid[yhi * g + xhi] * wx;
      out[static_cast<size_t>(y0 + y) * static_cast<size_t>(width) + static_cast<size_t>(x0 + x)] =
          scale * (top * (1 - wy) + bottom * wy);
    }
  }
}

ClipMethod parseClipMethod(std::string_view name, const std::string& where) {
  for (size_t i = 0; i < std::size(kMethodNames); ++i)
    if (name == kMethodNames[i] || name == kMethodNames[i].substr(5))
      return static_cast<ClipMethod>(i);
  throw Error(where, "unknown CLIP localizer '" + std::string(name) +
                         "' (known: clip-gradcam, clip-patch, clip-lang)");
}

const char* clipMethodName(ClipMethod method) {
  return kMethodNames[static_cast<size_t>(method)].data();
}

std::string clipGoalText(std::string_view goal) {
  const bool free_text = goal.find(' ') != std::string_view::npos;
  std::string text;
  if (free_text) {
    text = goal;
  } else {
    // A category name: snake_case or CamelCase to words.
    for (size_t i = 0; i < goal.size(); ++i) {
      const char c = goal[i];
      if (c == '_' || c == '-') {
        text += ' ';
      } else if (std::isupper(static_cast<unsigned char>(c)) && i > 0 &&
                 std::islower(static_cast<unsigned char>(goal[i - 1]))) {
        text += ' ';
        text += static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
      } else {
        text += static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
      }
    }
    // RoboTHOR spells it BasketBall; the object is a basketball.
    if (text == "basket ball") text = "basketball";
  }
  for (std::string_view article : {"a ", "an ", "the ", "A ", "An ", "The "})
    if (text.size() > article.size() && text.starts_with(article)) {
      text.erase(0, article.size());
      break;
    }
  return text;
}

const std::vector<std::string>& positionalPrompts() {
  static const std::vector<std::string> kPrompts = {
      "a photo of a {} in the top left.",    "a photo of a {} in the top.",
      "a photo of a {} in the top right.",   "a photo of a {} on the left.",
      "a photo of a {} in the center.",      "a photo of a {} on the right.",
      "a photo of a {} in the bottom left.", "a photo of a {} in the bottom.",
      "a photo of a {} in the bottom right."};
  return kPrompts;
}

ClipLocalizerSettings clipLocalizerSettings(const LocalizerConfig& config) {
  ClipLocalizerSettings s;
  s.method = parseClipMethod(config.method, "localizer.method");
  s.prompts = nn::parsePromptSet(config.prompts);
  s.threshold = s.method == ClipMethod::kGradCam ? config.gradcam_threshold
                : s.method == ClipMethod::kPatch ? config.patch_threshold
                                                 : config.lang_threshold;
  return s;
}

ClipLocalizer::ClipLocalizer(nn::ClipModel& model, nn::TextFeatureCache& texts,
                             ClipLocalizerSettings settings)
    : model_(model), texts_(texts), settings_(settings) {}

void ClipLocalizer::run(std::span<const ClipFrame> frames, std::span<const ClipQuery> queries,
                        std::span<float> maps, std::span<ClipAnswer> answers, bool masked,
                        std::span<float> frame_features) {
  if (queries.empty()) return;
  const int32_t width = frames[0].width, height = frames[0].height;
  for (const ClipFrame& f : frames)
    COW_ASSERT(f.width == width && f.height == height &&
               f.rgb.size() == static_cast<size_t>(width) * static_cast<size_t>(height) * 3);
  COW_ASSERT(maps.size() == queries.size() * static_cast<size_t>(width) * height);
  COW_ASSERT(answers.size() == queries.size());
  COW_ASSERT(frame_features.empty() ||
             (writesClipFeatures() &&
              frame_features.size() == frames.size() * static_cast<size_t>(model_.embedDim())));
  if (settings_.method == ClipMethod::kGradCam)
    runGradCam(frames, queries, maps, answers, masked, frame_features);
  else
    runNinths(frames, queries, maps, answers, masked, frame_features);
}

void ClipLocalizer::runGradCam(std::span<const ClipFrame> frames,
                               std::span<const ClipQuery> queries, std::span<float> maps,
                               std::span<ClipAnswer> answers, bool masked,
                               std::span<float> frame_features) {
  const int32_t size = model_.imageSize(), dim = model_.embedDim();
  const int32_t g = model_.architecture().grid();
  const size_t image_floats = 3 * static_cast<size_t>(size) * static_cast<size_t>(size);
  const int32_t width = frames[0].width, height = frames[0].height;
  const size_t frame_pixels = static_cast<size_t>(width) * static_cast<size_t>(height);
  const int64_t total = static_cast<int64_t>(queries.size());
  for (int64_t q0 = 0; q0 < total; q0 += kImagesPerCall) {
    const int64_t n = std::min(kImagesPerCall, total - q0);
    const size_t un = static_cast<size_t>(n);
    grow(pixels_, un * image_floats);
    grow(text_features_, un * static_cast<size_t>(dim));
    grow(features_, un * static_cast<size_t>(dim));
    grow(relevance_, un * static_cast<size_t>(g * g));
    grow(scores_, un);
    // Each query gets its frame's pixels: Grad-CAM's backward is per (image, text).
    tbb::parallel_for(
        int64_t{0}, n, traced([&](int64_t i) {
          const ClipFrame& f =
              frames[static_cast<size_t>(queries[static_cast<size_t>(q0 + i)].frame)];
          nn::clipPreprocess(
              f.rgb, f.width, f.height, size,
              std::span(pixels_).subspan(static_cast<size_t>(i) * image_floats, image_floats));
        }));
    for (size_t i = 0; i < un; ++i) {
      const std::span<const float> t =
          texts_.feature(settings_.prompts, queries[static_cast<size_t>(q0) + i].goal);
      std::copy(t.begin(), t.end(), text_features_.begin() + static_cast<ptrdiff_t>(i * dim));
    }
    model_.gradCam(std::span(pixels_).first(un * image_floats), n,
                   std::span(text_features_).first(un * static_cast<size_t>(dim)),
                   std::span(relevance_).first(un * static_cast<size_t>(g * g)),
                   std::span(scores_).first(un),
                   std::span(features_).first(un * static_cast<size_t>(dim)));
    // The image features do not depend on the text: any query of a frame gives its own.
    if (!frame_features.empty())
      for (size_t i = 0; i < un; ++i)
        std::copy_n(features_.begin() + static_cast<ptrdiff_t>(i * dim), dim,
                    frame_features.begin() +
                        static_cast<ptrdiff_t>(
                            static_cast<size_t>(queries[static_cast<size_t>(q0) + i].frame) * dim));
    tbb::parallel_for(
        int64_t{0}, n, traced([&](int64_t i) {
          const size_t q = static_cast<size_t>(q0 + i);
          const std::span<float> map = maps.subspan(q * frame_pixels, frame_pixels);
          relevanceToFrame(std::span(relevance_)
                               .subspan(static_cast<size_t>(i) * g * g, static_cast<size_t>(g * g)),
                           g, width, height, 10.0f, map);
          const float peak = *std::max_element(map.begin(), map.end());
          answers[q] = {peak, peak > settings_.threshold};
          if (!masked) return;
          for (float& v : map)
            v = answers[q].fired && v > settings_.threshold ? std::min(v, 1.0f) : 0;
        }));
  }
}

void ClipLocalizer::runNinths(std::span<const ClipFrame> frames, std::span<const ClipQuery> queries,
                              std::span<float> maps, std::span<ClipAnswer> answers, bool masked,
                              std::span<float> frame_features) {
  const bool patch = settings_.method == ClipMethod::kPatch;
  const int32_t size = model_.imageSize(), dim = model_.embedDim();
  const size_t image_floats = 3 * static_cast<size_t>(size) * static_cast<size_t>(size);
  const int32_t width = frames[0].width, height = frames[0].height;
  const size_t frame_pixels = static_cast<size_t>(width) * static_cast<size_t>(height);
  // Image features once per frame (the 9 crops for k-Patch, the whole frame for k-Lang),
  // whatever the number of goals asked of it.
  const int64_t per_frame = patch ? kNinths : 1;
  const int64_t images = static_cast<int64_t>(frames.size()) * per_frame;
  grow(features_, static_cast<size_t>(images) * static_cast<size_t>(dim));
  for (int64_t i0 = 0; i0 < images; i0 += kImagesPerCall) {
    const int64_t n = std::min(kImagesPerCall, images - i0);
    grow(pixels_, static_cast<size_t>(n) * image_floats);
    tbb::parallel_for(
        int64_t{0}, n, traced([&](int64_t i) {
          const int64_t image = i0 + i;
          const ClipFrame& f = frames[static_cast<size_t>(image / per_frame)];
          const std::span<float> out =
              std::span(pixels_).subspan(static_cast<size_t>(i) * image_floats, image_floats);
          if (patch)
            nn::clipPreprocess(f.rgb, f.width, f.height,
                               ninth(static_cast<int32_t>(image % kNinths), f.width, f.height),
                               size, out);
          else
            nn::clipPreprocess(f.rgb, f.width, f.height, size, out);
        }));
    model_.encodeImages(
        std::span(pixels_).first(static_cast<size_t>(n) * image_floats), n,
        std::span(features_).subspan(static_cast<size_t>(i0) * dim, static_cast<size_t>(n) * dim));
  }
  if (!frame_features.empty())  // k-Lang: the whole frame's pass
    std::copy_n(features_.begin(), frame_features.size(), frame_features.begin());
  const float scale = model_.logitScale();
  float logits[kNinths];
  for (size_t q = 0; q < queries.size(); ++q) {
    const ClipQuery& query = queries[q];
    const float* image = features_.data() + static_cast<size_t>(query.frame) * per_frame * dim;
    if (patch) {
      const std::span<const float> t = texts_.feature(settings_.prompts, query.goal);
      for (int32_t k = 0; k < kNinths; ++k)
        logits[k] = scale * dot(image + static_cast<size_t>(k) * dim, t.data(), dim);
    } else {
      for (int32_t k = 0; k < kNinths; ++k) {
        const std::span<const float> t = texts_.promptFeature(
            nn::fillTemplate(positionalPrompts()[static_cast<size_t>(k)], query.goal));
        logits[k] = scale * dot(image, t.data(), dim);
      }
    }
    const int32_t best = softmax(logits);
    answers[q] = {logits[best], logits[best] > settings_.threshold};
    const std::span<float> map = maps.subspan(q * frame_pixels, frame_pixels);
    std::fill(map.begin(), map.end(), 0.0f);
    if (!masked) {
      for (int32_t k = 0; k < kNinths; ++k)
        fillRect(map, width, ninth(k, width, height), logits[k]);
    } else if (answers[q].fired) {
      fillRect(map, width, ninth(best, width, height), logits[best]);
    }
  }
}

void ClipLocalizer::localize(const LocalizeInputs& inputs, Table& table) {
  const std::span<const int32_t> active = table.get(kActive);
  const std::span<const int32_t> goal_index = table.get(kGoalIndex);
  const std::span<int32_t> fired = table.get(kLocalizerFired);
  const std::vector<int64_t>& shape = table.info(kRgb.name).slot_shape;
  const int32_t height = static_cast<int32_t>(shape[0]), width = static_cast<int32_t>(shape[1]);
  const size_t pixels = static_cast<size_t>(width) * static_cast<size_t>(height);
  if (goal_texts_.size() != inputs.goals.size()) {
    goal_texts_.clear();
    for (const std::string& goal : inputs.goals) goal_texts_.push_back(clipGoalText(goal));
  }
  slots_.clear();
  frames_.clear();
  queries_.clear();
  for (int32_t slot = 0; slot < table.capacity(); ++slot) {
    if (active[slot] == 0) continue;
    queries_.push_back(
        {static_cast<int32_t>(frames_.size()), goal_texts_[static_cast<size_t>(goal_index[slot])]});
    frames_.push_back({table.slot(kRgb, slot), width, height});
    slots_.push_back(slot);
  }
  answers_.resize(queries_.size());
  // Saliency is written in place when the active slots are the first ones (the usual case with
  // a full batch); the answers' maps are gathered otherwise.
  std::span<float> all = table.get(kSaliency);
  const bool features = writesClipFeatures() && table.has(kClipFeatures.name);
  const auto dim = static_cast<size_t>(model_.embedDim());
  frame_features_.resize(features ? frames_.size() * dim : 0);
  run(frames_, queries_, all.first(queries_.size() * pixels), answers_, true, frame_features_);
  for (size_t i = queries_.size(); i-- > 0;) {
    const int32_t slot = slots_[i];
    if (static_cast<size_t>(slot) != i)
      std::memcpy(table.slot(kSaliency, slot).data(), all.data() + i * pixels,
                  pixels * sizeof(float));
    fired[slot] = answers_[i].fired;
    if (features)
      std::copy_n(frame_features_.begin() + static_cast<ptrdiff_t>(i * dim), dim,
                  table.slot(kClipFeatures, slot).begin());
  }
}

}  // namespace cow
