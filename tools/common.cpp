#include "tools/common.hpp"

#include <algorithm>
#include <atomic>
#include <csignal>
#include <fstream>

#include "engine/error.hpp"

#include "run/localizer_setup.hpp"

namespace cow::tools {

void addCatalogOptions(CLI::App& command, CatalogOptions& options) {
  command
      .add_option("--furniture-dir", options.furniture_dir,
                  "Folder of the Sweet Home 3D furniture catalogs (*.sh3f)")
      ->envname("COW_FURNITURE_DIR")
      ->capture_default_str();
}

Catalog openCatalog(const CatalogOptions& options) {
  CatalogPaths paths;
  paths.furniture_dir = options.furniture_dir;
  return Catalog::open(paths);
}

void addClipOptions(CLI::App& command, LocalizerConfig& config) {
  command.add_option("--clip-weights", config.weights,
                     "CLIP safetensors (Hugging Face CLIPModel or OpenCLIP layout); default: " +
                         defaultClipWeights().string());
  command.add_option("--prompts", config.prompts, "Prompt ensemble: openai, vg or simple")
      ->capture_default_str();
  command.add_option("--precision", config.precision, "CLIP matrix products: f32 or bf16")
      ->capture_default_str();
}

namespace {

std::atomic<int> g_signal{0};

extern "C" void onInterrupt(int signal) {
  if (g_signal.exchange(signal) != 0) {
    // The second one: what the signal does by default (signal() and raise() are safe here).
    std::signal(signal, SIG_DFL);
    std::raise(signal);
  }
}

}  // namespace

InterruptGuard::InterruptGuard() {
  g_signal = 0;
  std::signal(SIGINT, onInterrupt);
  std::signal(SIGTERM, onInterrupt);
}

InterruptGuard::~InterruptGuard() {
  std::signal(SIGINT, SIG_DFL);
  std::signal(SIGTERM, SIG_DFL);
}

int InterruptGuard::signal() const { return g_signal.load(); }

}  // namespace cow::tools
