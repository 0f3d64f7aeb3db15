// episodes.jsonl: one finished episode (EpisodeResult, systems/metrics.hpp) a line, appended as
// each episode ends, so that an interrupted run keeps everything it finished.
#pragma once

#include <filesystem>
#include <fstream>
#include <string>
#include <string_view>
#include <vector>

#include "systems/metrics.hpp"

namespace cow {

// One line of JSON, no newline, keys in this order: episode_id, index, scene, category,
// success_cow, success_habitat, spl, soft_spl, distance_to_goal, steps, path_length,
// geodesic_start, action_success_rate, ate, stopped, failure_reason, then the policy's fallback
// counts: retargets, goal_frontiers, map_resets (PolicyFallback). Floats are the shortest decimal
// that reads back to the same float; infinite distances are null.
std::string toJsonLine(const EpisodeResult& result);
// The inverse. Any key order; a missing, repeated or unknown key, a wrong type, an unknown
// failure reason or anything but one flat object raises cow::Error(where, ...), `where` being
// "file:line".
EpisodeResult parseJsonLine(std::string_view line, const std::string& where);

// Every result of an episodes.jsonl, in file order; blank lines are skipped. A malformed line
// or a repeated episode index raises cow::Error("path:line", ...); a missing file raises too.
std::vector<EpisodeResult> readEpisodes(const std::filesystem::path& path);
// Writes results as episodes.jsonl lines (replacing the file).
void writeEpisodes(const std::filesystem::path& path, const std::vector<EpisodeResult>& results);

// An episodes.jsonl open for appending: each write() is one line, flushed at once so that an
// interrupted run keeps every finished episode (--resume reads them back).
class EpisodeLog {
 public:
  // Creates the file if needed; cow::Error(path, ...) when it cannot be opened.
  explicit EpisodeLog(const std::filesystem::path& path);
  void write(const EpisodeResult& result);
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
  std::ofstream out_;
};

}  // namespace cow
