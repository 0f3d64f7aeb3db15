// cow clip classify IMAGE --labels a,b,c: CLIP's zero-shot probabilities of the labels.
// cow clip saliency IMAGE --text T --method gradcam|patch|lang --out PNG: where a CLIP localizer
// finds the text in the image (the CoW paper's Figure 2): the image, then the method's map over
// it with the region that fired outlined.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <numeric>
#include <string>
#include <vector>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "engine/config.hpp"
#include "engine/error.hpp"
#include "image/image.hpp"
#include "nn/image_preprocess.hpp"
#include "run/localizer_setup.hpp"
#include "tools/commands.hpp"
#include "tools/common.hpp"

namespace cow::tools {
namespace {

struct ClipOptions {
  std::string image;
  std::string labels;  // classify
  std::string text;    // saliency
  std::string method = "gradcam";
  std::string preset = "habitat-like";  // its thresholds
  float threshold = -1;                 // -1 (left out): the preset's
  std::string out;
  LocalizerConfig localizer;
};

std::vector<std::string> splitLabels(const std::string& text) {
  std::vector<std::string> labels;
  size_t start = 0;
  while (start <= text.size()) {
    const size_t comma = std::min(text.find(',', start), text.size());
    std::string label = text.substr(start, comma - start);
    label.erase(0, label.find_first_not_of(' '));
    label.erase(label.find_last_not_of(' ') + 1);
    if (!label.empty()) labels.push_back(label);
    start = comma + 1;
  }
  if (labels.empty())
    throw Error("--labels", "expected comma-separated labels, got '" + text + "'");
  return labels;
}

void classify(const ClipOptions& options) {
  const std::vector<std::string> labels = splitLabels(options.labels);
  const RgbImage image = readImage(options.image);
  std::unique_ptr<ClipStack> clip = loadClip(options.localizer);
  const nn::PromptSet prompts = nn::parsePromptSet(options.localizer.prompts);
  const int32_t size = clip->model.imageSize(), dim = clip->model.embedDim();
  std::vector<float> pixels(3 * static_cast<size_t>(size) * size), feature(dim);
  nn::clipPreprocess(image.rgb, image.width, image.height, size, pixels);
  clip->model.encodeImages(pixels, 1, feature);
  std::vector<float> logits;
  for (const std::string& label : labels) {
    const std::span<const float> t = clip->texts.feature(prompts, clipGoalText(label));
    logits.push_back(clip->model.logitScale() *
                     std::inner_product(t.begin(), t.end(), feature.begin(), 0.0f));
  }
  const float top = *std::max_element(logits.begin(), logits.end());
  float sum = 0;
  for (float& l : logits) sum += (l = std::exp(l - top));
  std::vector<size_t> order(labels.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(),
                   [&](size_t a, size_t b) { return logits[a] > logits[b]; });
  std::printf("%-32s %s\n", "label", "probability");
  for (size_t i : order) std::printf("%-32s %.4f\n", labels[i].c_str(), logits[i] / sum);
}

void saliency(const ClipOptions& options) {
  if (options.out.empty()) throw Error("--out", "give the PNG to write");
  const RgbImage image = readImage(options.image);
  Config config = presetConfig(options.preset);
  config.localizer.method = options.method;
  config.localizer.prompts = options.localizer.prompts;
  ClipLocalizerSettings settings = clipLocalizerSettings(config.localizer);
  // Left out (-1): the preset's. NaN once fell through to the default silently.
  if (options.threshold != -1.0f) {
    if (!(options.threshold >= 0.0f && options.threshold <= 1e6f))
      throw Error("--threshold", "must be a non-negative number (leave it out for the preset's)");
    settings.threshold = options.threshold;
  }
  std::unique_ptr<ClipStack> clip = loadClip(options.localizer);
  ClipLocalizer localizer(clip->model, clip->texts, settings);

  const std::string goal = clipGoalText(options.text);
  const ClipFrame frame{image.rgb, image.width, image.height};
  const ClipQuery query{0, goal};
  const size_t pixels = static_cast<size_t>(image.width) * image.height;
  std::vector<float> raw(pixels), mask(pixels);
  ClipAnswer answer, masked_answer;
  localizer.run({&frame, 1}, {&query, 1}, raw, {&answer, 1}, false);
  localizer.run({&frame, 1}, {&query, 1}, mask, {&masked_answer, 1}, true);

  // Left: the image. Right: the map (scaled to its own range, jet) over a dimmed image, with
  // the fired region outlined in white.
  cv::Mat rgb(image.height, image.width, CV_8UC3, const_cast<uint8_t*>(image.rgb.data()));
  cv::Mat bgr;
  cv::cvtColor(rgb, bgr, cv::COLOR_RGB2BGR);
  cv::Mat map(image.height, image.width, CV_32F, raw.data());
  double lo = 0, hi = 0;
  cv::minMaxLoc(map, &lo, &hi);
  cv::Mat map8;
  map.convertTo(map8, CV_8U, hi > lo ? 255.0 / (hi - lo) : 0.0,
                hi > lo ? -255.0 * lo / (hi - lo) : 0);
  cv::Mat heat;
  cv::applyColorMap(map8, heat, cv::COLORMAP_JET);
  cv::Mat overlay;
  cv::addWeighted(bgr, 0.5, heat, 0.5, 0, overlay);
  cv::Mat region(image.height, image.width, CV_32F, mask.data());
  cv::Mat region8 = region > 0;
  std::vector<std::vector<cv::Point>> contours;
  cv::findContours(region8, contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_SIMPLE);
  cv::drawContours(overlay, contours, -1, cv::Scalar(255, 255, 255), 2);
  cv::Mat both;
  cv::hconcat(bgr, overlay, both);
  if (!cv::imwrite(options.out, both)) throw Error(options.out, "cannot be written");
  std::printf("%s \"%s\": confidence %.4f (threshold %.4f), %s; map range [%.4g, %.4g]\n",
              clipMethodName(settings.method), goal.c_str(), answer.confidence, settings.threshold,
              answer.fired ? "fired" : "did not fire", lo, hi);
  std::printf("wrote %s\n", options.out.c_str());
}

}  // namespace

void registerClipCommand(CLI::App& app) {
  auto options = std::make_shared<ClipOptions>();
  CLI::App* clip = app.add_subcommand("clip", "Ask CLIP about an image");
  clip->require_subcommand(1);

  CLI::App* classify_cmd = clip->add_subcommand("classify", "Zero-shot label probabilities");
  classify_cmd->add_option("image", options->image, "PNG or JPEG")->required();
  classify_cmd->add_option("--labels", options->labels, "Comma-separated labels")->required();
  addClipOptions(*classify_cmd, options->localizer);
  classify_cmd->callback([options] { classify(*options); });

  CLI::App* saliency_cmd =
      clip->add_subcommand("saliency", "Where a CLIP localizer finds a text in an image");
  saliency_cmd->add_option("image", options->image, "PNG or JPEG")->required();
  saliency_cmd->add_option("--text", options->text, "What to look for")->required();
  saliency_cmd->add_option("--method", options->method, "gradcam, patch or lang")
      ->capture_default_str();
  saliency_cmd->add_option("--preset", options->preset, "Whose thresholds to use")
      ->capture_default_str();
  saliency_cmd->add_option("--threshold", options->threshold, "Override the method's threshold");
  saliency_cmd->add_option("--out", options->out, "PNG to write")->required();
  addClipOptions(*saliency_cmd, options->localizer);
  saliency_cmd->callback([options] { saliency(*options); });
}

}  // namespace cow::tools
