// Options several `cow` subcommands share: where the furniture catalogs are, CLIP's weights,
// prompts and precision, output folders, and stopping at a signal.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "engine/config.hpp"
#include "io/run_folder.hpp"
#include "scenes/catalog.hpp"

namespace cow::tools {

struct CatalogOptions {
  std::string furniture_dir = CatalogPaths{}.furniture_dir.string();
};
// --furniture-dir (or $COW_FURNITURE_DIR).
void addCatalogOptions(CLI::App& command, CatalogOptions& options);
Catalog openCatalog(const CatalogOptions& options);

// --clip-weights, --prompts and --precision, bound to a LocalizerConfig.
void addClipOptions(CLI::App& command, LocalizerConfig& config);

// While it lives, the first SIGINT or SIGTERM only raises a flag (signal()), so that a long
// command can stop at a clean point and write what it has; a second one ends the process at
// once, as the signal would have without it.
class InterruptGuard {
 public:
  InterruptGuard();
  ~InterruptGuard();
  InterruptGuard(const InterruptGuard&) = delete;
  InterruptGuard& operator=(const InterruptGuard&) = delete;
  int signal() const;  // the signal received, 0 while none has been
};

// Thrown by a command that stopped for a signal once it has written what it finished; the
// command ends with 128 + signal (130 for SIGINT, 143 for SIGTERM), as a shell reports it.
struct Interrupted {
  int signal = 0;
};

}  // namespace cow::tools
