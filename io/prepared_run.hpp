// What every driver of a dataset run prepares before anything is written (cow eval on each
// process, cow profile): the config from the preset and options, the localizer, the catalog, the
// dataset and the explorer. Bad input raises cow::Error.
#pragma once

#include <filesystem>
#include <memory>
#include <set>

#include "engine/config.hpp"
#include "engine/threads.hpp"
#include "io/evaluation.hpp"
#include "io/run_folder.hpp"
#include "io/video.hpp"
#include "run/localizer_setup.hpp"
#include "run/world.hpp"
#include "scenes/catalog.hpp"
#include "scenes/episodes.hpp"

namespace cow {

struct PreparedRun {
  Config config;
  std::unique_ptr<ThreadLimit> thread_limit;
  LoadedLocalizer loaded;
  std::unique_ptr<Catalog> catalog;
  std::filesystem::path episodes_file, houses_dir;
  ObjectNavDataset dataset;
  RunSource source;
  NavigationSetup setup;
  std::unique_ptr<Policy> explorer;
  Policy* policy = nullptr;
  std::unique_ptr<ClipStack> feature_clip;
  std::unique_ptr<ClipFeatureSystem> clip_features;
  std::set<int64_t> video_ids;
  std::set<int64_t> trajectory_ids;
  VideoCodec video_codec = VideoCodec::kH264;
};

// The run `options` describe (batch clamped to the episodes; the thread limit held while the
// result lives); `hooks.policy`, when given, is the explorer (python).
std::unique_ptr<PreparedRun> prepareRun(const EvaluationOptions& options,
                                        const EvaluationHooks& hooks = {});

}  // namespace cow
