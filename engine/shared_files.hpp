// Files that several processes (MPI ranks, parallel cow runs) fill at once: the model cache,
// the built-in benchmark. Each is written under a name of its own and renamed into place, so a
// reader sees no file or a whole one; a build lock lets one process build an item while the
// others wait for it instead of building it again.
#pragma once

#include <filesystem>
#include <string_view>

namespace cow {

// `target` with a suffix no other process or call uses (".tmp.<pid>.<n>"): a temporary name in
// the same folder, for a rename over `target`.
std::filesystem::path uniqueTempPath(const std::filesystem::path& target);

// Writes `bytes` to `path` through uniqueTempPath and a rename; cow::Error(path, ...) when it
// cannot, leaving no temporary file behind.
void writeFileAtomically(const std::filesystem::path& path, std::string_view bytes);

// Holds an exclusive advisory lock on `path` (created if needed) for its lifetime, waiting for
// any other holder: the system releases it when its process ends, however it ends. The file is
// removed when released: whoever takes a lock checks again for what it was to build (a waiter
// on the removed file, or a newcomer on a new one, finds it built), so none is left behind.
class BuildLock {
 public:
  explicit BuildLock(const std::filesystem::path& path);
  ~BuildLock();
  BuildLock(const BuildLock&) = delete;
  BuildLock& operator=(const BuildLock&) = delete;
  // False when the lock file could not be opened (a read-only cache): nothing is held then, and
  // the caller builds without waiting.
  bool held() const { return fd_ >= 0; }

 private:
  std::filesystem::path path_;
  int fd_ = -1;
};

}  // namespace cow
