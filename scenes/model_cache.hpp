// The binary model cache: one file per fitted model under <cache>/<package key>/, so a warm
// start reads a few megabytes instead of parsing OBJ text. Files are written atomically
// (temp + rename), and a file whose header or sizes do not check out is ignored.
#pragma once

#include <cstdint>
#include <filesystem>
#include <optional>

#include "scenes/catalog.hpp"

namespace cow {

// Bump when parsing or fitting changes what a model looks like: it renames the cache folder.
inline constexpr uint32_t kModelConverterVersion = 1;

// Writes `model` to `path` atomically; false (after a warning) when the disk refuses.
bool writeCachedModel(const std::filesystem::path& path, const Model& model);

// The model stored at `path`, or nullopt when the file is absent, truncated or not a cow model
// cache file of this version.
std::optional<Model> readCachedModel(const std::filesystem::path& path);

}  // namespace cow
