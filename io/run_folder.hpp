// A run folder (cow eval's --out) and who may write into it: one process at a time (RUN/.lock),
// and only results of one config and one dataset (RUN/config.json, RUN/run.json), so that
// --resume never mixes results computed under two of them.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>

#include "engine/config.hpp"
#include "scenes/episodes.hpp"

namespace cow {

// Makes `dir` (and its parents) ready to write into, for the flag that named it: cow::Error(flag,
// ...) in one line when it is a file, cannot be created or is not writable, before any work.
void prepareOutputDir(const std::filesystem::path& dir, const std::string& flag);
// The same for a file (or a prefix of files) to be written: its folder ready, the name not a
// folder's.
void prepareOutputFile(const std::filesystem::path& file, const std::string& flag);

// What a run's episodes come from.
struct RunSource {
  std::string dataset;      // the episode file, as given
  std::string fingerprint;  // 16 hex digits: FNV-1a of the episode file and its house files
  int64_t episodes = 0;     // in the file (before --limit)
};

// The source of `dataset`, read from `dataset_file`, whose houses are in `houses_dir`: the
// fingerprint covers the file's bytes and those of every house file its episodes name, in
// scene-id order. cow::Error naming a file that cannot be read.
RunSource runSourceOf(const std::filesystem::path& dataset_file,
                      const std::filesystem::path& houses_dir, const ObjectNavDataset& dataset);

// Holds RUN/.lock (an advisory lock the system releases when the process ends, however it
// ends) for its lifetime. The file says which process holds it.
class RunFolderLock {
 public:
  // cow::Error(RUN/.lock, "another cow eval (pid P on HOST) is writing this run folder") while
  // a live process holds it; a lock left by a process that died is taken over, and said once.
  explicit RunFolderLock(const std::filesystem::path& dir);
  ~RunFolderLock();
  RunFolderLock(const RunFolderLock&) = delete;
  RunFolderLock& operator=(const RunFolderLock&) = delete;

 private:
  std::filesystem::path path_;
  int fd_ = -1;
};

// Whether RUN/'s results may be continued under `config` and `source`: cow::Error(RUN/config.json,
// "... key: recorded -> now, ...") naming every config key that differs (threads and batch_size
// change no result, so they may), or cow::Error(RUN/run.json, ...) for another dataset or other
// houses. A folder that records neither passes.
void checkResumable(const std::filesystem::path& dir, const Config& config,
                    const RunSource& source);

// Writes RUN/config.json and RUN/run.json.
void recordRun(const std::filesystem::path& dir, const Config& config, const RunSource& source);

}  // namespace cow
