#include "run/localizer_setup.hpp"

#include "engine/data_dir.hpp"
#include "engine/error.hpp"
#include "engine/log.hpp"
#include "nn/gemm.hpp"
#include "scenes/catalog.hpp"
#include "systems/localize/oracle.hpp"

namespace cow {

namespace fs = std::filesystem;

fs::path defaultClipWeights() {
  return cowCacheDir() / "clip" / "openai-clip-vit-base-patch32.safetensors";
}

fs::path resolveClipWeights(const std::string& path) {
  const fs::path file = path.empty() ? defaultClipWeights() : fs::path(path);
  if (!fs::is_regular_file(file))
    throw Error("--clip-weights",
                "no CLIP weights at " + file.string() +
                    ": run tools/get-clip-weights (downloads openai/clip-vit-base-patch32 from "
                    "Hugging Face into the cache) or pass --clip-weights FILE.safetensors");
  return file;
}

ClipStack::ClipStack(const nn::ClipWeights& weights, nn::ClipModelOptions options)
    : model(weights, options),
      tokenizer(nn::ClipTokenizer::load(dataDir() / "clip" / "bpe_simple_vocab_16e6.txt.gz")),
      texts(model, tokenizer) {}

std::unique_ptr<ClipStack> loadClip(const LocalizerConfig& config) {
  nn::parsePromptSet(config.prompts);  // a bad --prompts fails before the weights load
  nn::ClipModelOptions options;
  if (config.precision == "bf16")
    options.precision = nn::Precision::kBF16;
  else if (config.precision != "f32")
    throw Error("--precision", "unknown precision '" + config.precision + "' (known: f32, bf16)");
  const fs::path file = resolveClipWeights(config.weights);
  const nn::ClipWeights weights = nn::loadClipWeights(file);
  auto stack = std::make_unique<ClipStack>(weights, options);
  const int32_t emulated = stack->model.bf16EmulatedLayers();
  const int32_t layers = stack->model.linearLayers();
  std::string notes;  // what this CPU changes about the products
  if (emulated == layers)
    notes = ", emulated in f32: this CPU has no row-stable bf16 matrix kernels";
  else if (emulated > 0)
    notes = ", " + std::to_string(emulated) + " of " + std::to_string(layers) +
            " layers emulated in f32: their bf16 kernels are not row-stable on this CPU";
  if (stack->model.padsChunks())
    notes += ", images in chunks of 4: this CPU's kernels give a smaller chunk other bits";
  logInfo("CLIP: " + weights.architecture.describe() + " from " + file.string() + " (" +
          nn::layoutName(weights.layout) + " layout, " + config.precision + notes + ")");
  return stack;
}

void chooseLocalizer(const std::string& method, const LocalizerConfig& clip_options,
                     LocalizerConfig& config) {
  if (method != "oracle") parseClipMethod(method, "--localizer");
  nn::parsePromptSet(clip_options.prompts);
  config.method = method;
  config.weights = clip_options.weights;
  config.prompts = clip_options.prompts;
  config.precision = clip_options.precision;
}

LoadedLocalizer loadLocalizer(LocalizerConfig& config, float oracle_min_fraction) {
  LoadedLocalizer loaded;
  if (config.method == "oracle") {
    loaded.localizer = std::make_unique<OracleLocalizer>(oracle_min_fraction);
    return loaded;
  }
  const ClipLocalizerSettings settings = clipLocalizerSettings(config);
  loaded.clip = loadClip(config);
  config.weights = resolveClipWeights(config.weights).string();
  auto clip_localizer =
      std::make_unique<ClipLocalizer>(loaded.clip->model, loaded.clip->texts, settings);
  loaded.clip_localizer = clip_localizer.get();
  loaded.localizer = std::move(clip_localizer);
  return loaded;
}

nn::ClipModel& featureModel(const LoadedLocalizer& loaded, const LocalizerConfig& config,
                            std::unique_ptr<ClipStack>& owned) {
  if (loaded.clip) return loaded.clip->model;
  owned = loadClip(config);
  return owned->model;
}

}  // namespace cow
