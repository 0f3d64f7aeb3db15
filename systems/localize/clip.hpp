// The CLIP localizers, CoW's three ways of asking a frozen CLIP model where the goal is:
//   clip-gradcam  Grad-CAM for ViT (Chefer et al.) on the final block: relevance of each patch to
//                 100 <image, text>, bilinear to the frame; fires where 10 x relevance exceeds
//                 the threshold, which is also the mask.
//   clip-patch    k-Patch (k = 9): the frame's 3 x 3 crops through the image encoder in one
//                 batch, softmax over the 9 crop scores; fires when the best crop's exceeds the
//                 threshold, and that crop is the mask.
//   clip-lang     k-Lang (k = 9): one image pass against 9 positional prompts ("a photo of a
//                 plant in the top left."...), softmax; fires above the threshold, and that
//                 position's ninth of the frame is the mask.
// Every method runs batched: all the frames of a tick (and, for the localization benchmark, all
// the categories asked of each) go through the encoder together, in fixed chunks.
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "engine/config.hpp"
#include "nn/clip_model.hpp"
#include "nn/prompts.hpp"
#include "systems/localize/localizer.hpp"

namespace cow {

enum class ClipMethod : int32_t { kGradCam, kPatch, kLang };
// "clip-gradcam", "clip-patch", "clip-lang" (the "clip-" may be left out); cow::Error(where,...)
// naming the known methods otherwise.
ClipMethod parseClipMethod(std::string_view name, const std::string& where);
const char* clipMethodName(ClipMethod method);  // "clip-gradcam"...

// The words CLIP is shown for a goal: benchmark category names become phrases
// ("chest_of_drawers" -> "chest of drawers", "AlarmClock" -> "alarm clock"); free text stays as
// written, less a leading article, since every template supplies one ("a blue stuffed cow" ->
// "blue stuffed cow").
std::string clipGoalText(std::string_view goal);

// k-Lang's positional prompts: the 3 x 3 grid's cells, row-major from the top left, each with one
// "{}" for the goal.
const std::vector<std::string>& positionalPrompts();

// A g x g patch-grid map over a frame: bilinear (as torch's interpolate, align_corners=False)
// over the frame's centre square, which is what CLIP's resize and centre crop show the model;
// times `scale`, and zero outside the square. out is [height, width].
void relevanceToFrame(std::span<const float> grid, int32_t g, int32_t width, int32_t height,
                      float scale, std::span<float> out);

struct ClipLocalizerSettings {
  ClipMethod method = ClipMethod::kGradCam;
  nn::PromptSet prompts = nn::PromptSet::kOpenAi;
  float threshold = 0.375f;
};
// The method, prompt set and that method's threshold from a run's config.
ClipLocalizerSettings clipLocalizerSettings(const LocalizerConfig& config);

// One RGB frame, [height, width, 3] uint8.
struct ClipFrame {
  std::span<const uint8_t> rgb;
  int32_t width = 0, height = 0;
};
// One question: where is `goal` (as clipGoalText gives it) in frames[frame]?
struct ClipQuery {
  int32_t frame = 0;
  std::string_view goal;
};
struct ClipAnswer {
  float confidence = 0;  // what is compared with the threshold: max 10 x relevance, or a softmax
  int32_t fired = 0;
};

class ClipLocalizer final : public Localizer {
 public:
  // The model and the cache must outlive the localizer.
  ClipLocalizer(nn::ClipModel& model, nn::TextFeatureCache& texts, ClipLocalizerSettings settings);
  const char* name() const override { return clipMethodName(settings_.method); }
  const ClipLocalizerSettings& settings() const { return settings_; }

  // Every active slot's frame against its goal, in one batched run.
  void localize(const LocalizeInputs& inputs, Table& table) override;
  // Grad-CAM's forward pass and k-Lang's image pass see the whole frame as ClipFeatureSystem
  // does; k-Patch's nine crops do not.
  bool writesClipFeatures() const override { return settings_.method != ClipMethod::kPatch; }

  // The batched core. All frames have the same size; maps holds one [height, width] map per
  // query, in query order. masked: the saliency the agent maps (zero unless fired, and then only
  // the fired region, values in [0, 1]); otherwise the method's raw map over the whole frame
  // (10 x relevance, or each ninth's softmax), for pictures. frame_features, when not empty
  // ([frames, embed_dim], writesClipFeatures() methods only): each frame's L2-normalized image
  // features from the same pass, for every frame a query asks of.
  void run(std::span<const ClipFrame> frames, std::span<const ClipQuery> queries,
           std::span<float> maps, std::span<ClipAnswer> answers, bool masked = true,
           std::span<float> frame_features = {});

 private:
  void runGradCam(std::span<const ClipFrame> frames, std::span<const ClipQuery> queries,
                  std::span<float> maps, std::span<ClipAnswer> answers, bool masked,
                  std::span<float> frame_features);
  void runNinths(std::span<const ClipFrame> frames, std::span<const ClipQuery> queries,
                 std::span<float> maps, std::span<ClipAnswer> answers, bool masked,
                 std::span<float> frame_features);

  nn::ClipModel& model_;
  nn::TextFeatureCache& texts_;
  ClipLocalizerSettings settings_;
  // Scratch, grown once to the largest chunk.
  std::vector<float> pixels_, features_, text_features_, relevance_, scores_, frame_features_;
  std::vector<std::string> goal_texts_;  // per goal index, for localize()
  std::vector<ClipFrame> frames_;
  std::vector<ClipQuery> queries_;
  std::vector<ClipAnswer> answers_;
  std::vector<int32_t> slots_;
};

}  // namespace cow
