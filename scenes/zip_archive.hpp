// Read-only access to the members of a zip file (.sh3f catalogs, sweethome3d.jar) through
// libzip. One mutex per archive: libzip handles are not safe to share between threads.
#pragma once

#include <cstdint>
#include <filesystem>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

struct zip;

namespace cow {

class ZipArchive {
 public:
  // Throws cow::Error naming the file when it is missing, truncated or not a zip.
  explicit ZipArchive(const std::filesystem::path& path);
  ~ZipArchive();
  ZipArchive(const ZipArchive&) = delete;
  ZipArchive& operator=(const ZipArchive&) = delete;

  const std::filesystem::path& path() const { return path_; }

  // Member names, in the archive's order ("scopia/chair/chair.obj").
  const std::vector<std::string>& names() const { return names_; }
  bool contains(std::string_view name) const;

  // The member's bytes; nullopt when absent. Throws cow::Error naming the archive and the
  // member when its data is corrupt (bad CRC, truncated stream). `ignore_case` matches names
  // case-insensitively (models written on Windows name their textures loosely).
  std::optional<std::string> read(std::string_view name, bool ignore_case = false) const;

 private:
  std::filesystem::path path_;
  zip* archive_ = nullptr;
  std::vector<std::string> names_;
  mutable std::mutex mutex_;
};

}  // namespace cow
