// Continuous batching: episodes come from a dataset in order; when a slot's episode finishes,
// the caller reports it, its result is emitted and the slot takes the next episode, so the
// batch stays full until the dataset runs dry. Slot assignment never affects an episode's
// outcome (its random streams are keyed by episode id), only which slot it runs in.
#pragma once

#include <cstdint>
#include <functional>
#include <span>
#include <vector>

namespace cow {

// One finished episode, in the order episodes finished.
struct FinishedEpisode {
  int64_t episode_id = -1;
  int32_t slot = -1;         // the slot it ran in (its table row is still intact)
  int64_t finish_index = 0;  // 0 for the first episode to finish in this stream
};

class EpisodeStream {
 public:
  static constexpr int64_t kNoEpisode = -1;

  // `episode_ids`: the dataset's episodes in dataset order (each non-negative, no repeats;
  // repeats raise cow::Error). `skip`: ids already done by an earlier run (--resume), which
  // are never started; ids in `skip` that are not in the dataset are ignored with a warning.
  EpisodeStream(std::vector<int64_t> episode_ids, int32_t capacity,
                std::span<const int64_t> skip = {});

  // Called from finish() with each finished episode, before its slot can be refilled: the
  // place to read the slot's metrics and write the result line.
  void onFinish(std::function<void(const FinishedEpisode&)> callback);

  // Gives every free slot the next pending episode, lowest slot first; returns the slots that
  // just received one (the caller resets their rows), ascending. Valid until the next call.
  std::span<const int32_t> fill();

  // The episode in `slot` is over. Finishing a free slot is a programmer error.
  FinishedEpisode finish(int32_t slot);

  int32_t capacity() const { return static_cast<int32_t>(slot_episode_.size()); }
  // The episode running in each slot, kNoEpisode for a free one: [Size: capacity].
  std::span<const int64_t> slotEpisodes() const { return slot_episode_; }
  int64_t episodeIn(int32_t slot) const;
  // 1 for a slot running an episode, 0 for a free one: [Size: capacity], an `int32_t` column
  // shape that activeSlots() (engine/table.hpp) reads.
  std::span<const int32_t> activeFlags() const { return active_; }

  // The episodes not started yet, in the order they will start.
  std::span<const int64_t> upcoming() const {
    return std::span<const int64_t>(queue_).subspan(static_cast<size_t>(next_));
  }

  int32_t activeCount() const { return active_count_; }
  int64_t pendingCount() const { return static_cast<int64_t>(queue_.size()) - next_; }
  int64_t finishedCount() const { return static_cast<int64_t>(finished_.size()); }
  int64_t skippedCount() const { return skipped_; }
  int64_t total() const { return static_cast<int64_t>(queue_.size()); }  // excluding skipped
  // Nothing running and nothing left to start.
  bool done() const { return active_count_ == 0 && pendingCount() == 0; }
  // Every finished episode so far, in finishing order.
  std::span<const FinishedEpisode> finished() const { return finished_; }

 private:
  std::vector<int64_t> queue_;  // dataset order, skipped ids removed
  int64_t next_ = 0;            // index into queue_ of the next episode to start
  int64_t skipped_ = 0;
  std::vector<int64_t> slot_episode_;
  std::vector<int32_t> active_;
  int32_t active_count_ = 0;
  std::vector<int32_t> filled_;            // scratch returned by fill(), capacity reserved
  std::vector<FinishedEpisode> finished_;  // capacity reserved for every episode
  std::function<void(const FinishedEpisode&)> on_finish_;
};

}  // namespace cow
