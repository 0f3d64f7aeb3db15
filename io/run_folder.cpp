#include "io/run_folder.hpp"

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <map>
#include <set>

#include "engine/error.hpp"
#include "engine/hash.hpp"
#include "engine/log.hpp"
#include "json/json.hpp"
#include "run/houses.hpp"

namespace cow {
namespace fs = std::filesystem;
namespace {

std::string hex(uint64_t h) {
  char text[17];
  std::snprintf(text, sizeof text, "%016llx", static_cast<unsigned long long>(h));
  return text;
}

// Every leaf of a config's JSON by its dotted key, as compact JSON text.
void flatten(const nlohmann::json& j, const std::string& prefix,
             std::map<std::string, std::string>& out) {
  if (j.is_object()) {
    for (const auto& [key, value] : j.items())
      flatten(value, prefix.empty() ? key : prefix + "." + key, out);
    return;
  }
  out[prefix] = j.dump();
}

// Config keys that decide nothing about any result (results are the same for every thread count
// and batch size).
bool changesNoResult(const std::string& key) { return key == "threads" || key == "batch_size"; }

std::string hostName() {
  char name[256] = {};
  if (::gethostname(name, sizeof name - 1) != 0) return "?";
  return name;
}

}  // namespace

RunSource runSourceOf(const fs::path& dataset_file, const fs::path& houses_dir,
                      const ObjectNavDataset& dataset) {
  RunSource source;
  source.dataset = dataset_file.string();
  source.episodes = static_cast<int64_t>(dataset.episodes.size());
  uint64_t h = fnv1a(readFileBytes(dataset_file));
  std::set<std::string> scenes;
  for (const ObjectNavEpisode& e : dataset.episodes) scenes.insert(e.scene_id);
  for (const std::string& scene : scenes) {
    h = fnv1a(scene, h);
    h = fnv1a(readFileBytes(houseFileFor(houses_dir, scene)), h);
  }
  source.fingerprint = hex(h);
  return source;
}

RunFolderLock::RunFolderLock(const fs::path& dir) : path_(dir / ".lock") {
  fd_ = ::open(path_.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (fd_ < 0) throw Error(path_.string(), std::string("cannot open: ") + std::strerror(errno));
  std::string holder(256, '\0');
  const ssize_t n = ::pread(fd_, holder.data(), holder.size() - 1, 0);
  holder.resize(n > 0 ? static_cast<size_t>(n) : 0);
  while (!holder.empty() && (holder.back() == '\n' || holder.back() == '\0')) holder.pop_back();
  if (::flock(fd_, LOCK_EX | LOCK_NB) != 0) {
    ::close(fd_);
    fd_ = -1;
    throw Error(path_.string(),
                "another cow eval (" + (holder.empty() ? "?" : holder) +
                    ") is writing this run folder: wait for it, or use another --out");
  }
  // Ours now. A holder still named in the file died without releasing it.
  if (!holder.empty())
    logWarning("taking over " + path_.string() + " from " + holder +
               ", which is no longer running");
  const std::string me = "pid " + std::to_string(::getpid()) + " on " + hostName() + "\n";
  if (::ftruncate(fd_, 0) != 0 ||
      ::pwrite(fd_, me.data(), me.size(), 0) != static_cast<ssize_t>(me.size()))
    throw Error(path_.string(), std::string("cannot write: ") + std::strerror(errno));
}

RunFolderLock::~RunFolderLock() {
  if (fd_ < 0) return;
  // Emptied, then released: a file still naming a process means that process died holding it.
  const int emptied = ::ftruncate(fd_, 0);
  (void)emptied;  // nothing to do about it while unwinding; the next run says it took over
  ::flock(fd_, LOCK_UN);
  ::close(fd_);
}

void checkResumable(const fs::path& dir, const Config& config, const RunSource& source) {
  const fs::path config_path = dir / "config.json";
  if (fs::exists(config_path)) {
    std::map<std::string, std::string> recorded, now;
    flatten(toJson(loadConfig(config_path)), "", recorded);
    flatten(toJson(config), "", now);
    std::string differences;
    for (const auto& [key, value] : now) {
      const auto it = recorded.find(key);
      const std::string before = it == recorded.end() ? "(none)" : it->second;
      if (before == value || changesNoResult(key)) continue;
      differences += (differences.empty() ? "" : ", ") + key + " " + before + " -> " + value;
    }
    if (!differences.empty())
      throw Error(config_path.string(),
                  "--resume with another config (" + differences +
                      "): its results would mix with these; resume with the recorded settings, or "
                      "use another --out");
  }
  const fs::path run_path = dir / "run.json";
  if (fs::exists(run_path)) {
    const Json run = readJsonFile(run_path);
    const JsonFields f(run, "", run_path.string());
    const std::string dataset = f.str("dataset"), fingerprint = f.str("fingerprint");
    if (fingerprint != source.fingerprint)
      throw Error(run_path.string(),
                  "--resume with other episodes or houses (recorded: " + dataset +
                      ", fingerprint " + fingerprint + "; now: " + source.dataset +
                      ", fingerprint " + source.fingerprint +
                      "): use the recorded dataset, or another --out");
  }
}

void recordRun(const fs::path& dir, const Config& config, const RunSource& source) {
  saveConfig(config, dir / "config.json");
  Json run = Json::object();
  run["dataset"] = source.dataset;
  run["fingerprint"] = source.fingerprint;
  run["episodes"] = source.episodes;
  const fs::path path = dir / "run.json";
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out << prettyJson(run, 0, 2) << "\n";
  out.flush();
  if (!out) throw Error(path.string(), "write failed");
}

void prepareOutputDir(const std::filesystem::path& dir, const std::string& flag) {
  namespace fs = std::filesystem;
  const std::string where = flag + " " + dir.string();
  std::error_code ec;
  if (fs::exists(dir, ec) && !fs::is_directory(dir, ec))
    throw Error(where, "is a file, not a folder");
  fs::create_directories(dir, ec);
  if (ec) throw Error(where, "cannot create the folder (" + ec.message() + ")");
  // Writable: a probe file is created and removed (permissions alone do not tell, e.g. for root
  // on a read-only mount).
  const fs::path probe = dir / ".cow-write-probe";
  {
    std::ofstream out(probe);
    if (!out) throw Error(where, "cannot write into the folder");
  }
  fs::remove(probe, ec);
}

void prepareOutputFile(const std::filesystem::path& file, const std::string& flag) {
  std::error_code ec;
  if (std::filesystem::is_directory(file, ec))
    throw Error(flag + " " + file.string(), "is a folder, not a file");
  if (file.has_parent_path()) prepareOutputDir(file.parent_path(), flag);
}

}  // namespace cow
