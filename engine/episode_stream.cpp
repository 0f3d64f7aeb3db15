#include "engine/episode_stream.hpp"

#include <algorithm>
#include <string>

#include "engine/error.hpp"
#include "engine/log.hpp"

namespace cow {

EpisodeStream::EpisodeStream(std::vector<int64_t> episode_ids, int32_t capacity,
                             std::span<const int64_t> skip) {
  COW_ASSERT(capacity > 0);
  std::vector<int64_t> sorted = episode_ids;
  std::sort(sorted.begin(), sorted.end());
  for (size_t i = 0; i < sorted.size(); ++i) {
    if (sorted[i] < 0)
      throw Error("episodes", "episode id " + std::to_string(sorted[i]) + " is negative");
    if (i > 0 && sorted[i] == sorted[i - 1])
      throw Error("episodes", "episode id " + std::to_string(sorted[i]) + " appears twice");
  }
  std::vector<int64_t> skip_sorted(skip.begin(), skip.end());
  std::sort(skip_sorted.begin(), skip_sorted.end());
  skip_sorted.erase(std::unique(skip_sorted.begin(), skip_sorted.end()), skip_sorted.end());

  queue_.reserve(episode_ids.size());
  for (int64_t id : episode_ids) {
    if (std::binary_search(skip_sorted.begin(), skip_sorted.end(), id)) {
      ++skipped_;
    } else {
      queue_.push_back(id);
    }
  }
  const int64_t unknown = static_cast<int64_t>(skip_sorted.size()) - skipped_;
  if (unknown > 0)
    logWarning("resume: " + std::to_string(unknown) +
               " finished episode ids are not in this dataset; ignoring them");

  slot_episode_.assign(static_cast<size_t>(capacity), kNoEpisode);
  active_.assign(static_cast<size_t>(capacity), 0);
  filled_.reserve(static_cast<size_t>(capacity));
  finished_.reserve(queue_.size());
}

void EpisodeStream::onFinish(std::function<void(const FinishedEpisode&)> callback) {
  on_finish_ = std::move(callback);
}

std::span<const int32_t> EpisodeStream::fill() {
  filled_.clear();
  for (int32_t s = 0; s < capacity() && next_ < total(); ++s) {
    if (active_[static_cast<size_t>(s)] != 0) continue;
    slot_episode_[static_cast<size_t>(s)] = queue_[static_cast<size_t>(next_++)];
    active_[static_cast<size_t>(s)] = 1;
    ++active_count_;
    filled_.push_back(s);
  }
  return filled_;
}

int64_t EpisodeStream::episodeIn(int32_t slot) const {
  COW_ASSERT(slot >= 0 && slot < capacity());
  return slot_episode_[static_cast<size_t>(slot)];
}

FinishedEpisode EpisodeStream::finish(int32_t slot) {
  COW_ASSERT(slot >= 0 && slot < capacity());
  COW_ASSERT(active_[static_cast<size_t>(slot)] != 0);
  const FinishedEpisode f{slot_episode_[static_cast<size_t>(slot)], slot,
                          static_cast<int64_t>(finished_.size())};
  finished_.push_back(f);
  if (on_finish_) on_finish_(f);
  slot_episode_[static_cast<size_t>(slot)] = kNoEpisode;
  active_[static_cast<size_t>(slot)] = 0;
  --active_count_;
  return f;
}

}  // namespace cow
