#include "engine/episode_stream.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <numeric>
#include <set>
#include <vector>

#include "engine/error.hpp"
#include "engine/rng.hpp"

namespace cow {
namespace {

std::vector<int64_t> iota(int64_t n, int64_t first = 0) {
  std::vector<int64_t> v(static_cast<size_t>(n));
  std::iota(v.begin(), v.end(), first);
  return v;
}

// Drives a stream the way the engine does: fill, then each tick finish the slots whose
// episode has run its length. Lengths come from a fixed-seed stream keyed by episode id.
struct Drive {
  std::vector<int64_t> emitted;     // episode ids in finishing order (callback)
  std::vector<int32_t> min_active;  // active count after each fill while work remained
  std::set<int32_t> slots_used;
  int64_t fills = 0;
};

Drive run(EpisodeStream& stream, uint64_t seed) {
  Drive d;
  stream.onFinish([&](const FinishedEpisode& f) { d.emitted.push_back(f.episode_id); });
  std::vector<int32_t> remaining(static_cast<size_t>(stream.capacity()), 0);
  while (!stream.done()) {
    for (int32_t s : stream.fill()) {
      Rng rng(seed, stream.episodeIn(s), rng_streams::kEpisode);
      remaining[static_cast<size_t>(s)] = static_cast<int32_t>(rng.uniformInt(1, 7));
      d.slots_used.insert(s);
    }
    ++d.fills;
    // While episodes remain to start, every slot is busy.
    if (stream.pendingCount() > 0) d.min_active.push_back(stream.activeCount());
    for (int32_t s = 0; s < stream.capacity(); ++s) {
      if (stream.activeFlags()[static_cast<size_t>(s)] == 0) continue;
      if (--remaining[static_cast<size_t>(s)] <= 0) stream.finish(s);
    }
  }
  return d;
}

TEST(EpisodeStream, EveryEpisodeRunsExactlyOnce) {
  EpisodeStream stream(iota(100), 8);
  const Drive d = run(stream, 42);
  ASSERT_EQ(d.emitted.size(), 100u);
  std::vector<int64_t> sorted = d.emitted;
  std::sort(sorted.begin(), sorted.end());
  EXPECT_EQ(sorted, iota(100));
  EXPECT_EQ(stream.finishedCount(), 100);
  EXPECT_EQ(stream.pendingCount(), 0);
  EXPECT_EQ(stream.activeCount(), 0);
  // Varying lengths make the finishing order differ from the dataset order.
  EXPECT_NE(d.emitted, iota(100));
  // finished() agrees with the callback, in the same order, with increasing indices.
  ASSERT_EQ(stream.finished().size(), 100u);
  for (size_t i = 0; i < 100; ++i) {
    EXPECT_EQ(stream.finished()[i].episode_id, d.emitted[i]);
    EXPECT_EQ(stream.finished()[i].finish_index, static_cast<int64_t>(i));
  }
}

TEST(EpisodeStream, BatchStaysFullAndSlotsAreReused) {
  EpisodeStream stream(iota(50), 6);
  const Drive d = run(stream, 7);
  ASSERT_FALSE(d.min_active.empty());
  for (int32_t a : d.min_active) EXPECT_EQ(a, 6);
  EXPECT_EQ(d.slots_used, (std::set<int32_t>{0, 1, 2, 3, 4, 5}));
  // 50 episodes in 6 slots: slots were refilled many times.
  EXPECT_GT(d.fills, 50 / 6);
}

TEST(EpisodeStream, OutcomesDoNotDependOnTheBatchSize) {
  // Each episode's length is drawn from its own stream; with B = 1 and B = 7 every episode
  // runs for the same number of ticks, whatever slot it lands in.
  auto ticksPerEpisode = [](int32_t capacity) {
    EpisodeStream stream(iota(40), capacity);
    std::vector<int32_t> ticks(40, 0);
    std::vector<int32_t> remaining(static_cast<size_t>(capacity), 0);
    while (!stream.done()) {
      for (int32_t s : stream.fill()) {
        Rng rng(5, stream.episodeIn(s), rng_streams::kEpisode);
        remaining[static_cast<size_t>(s)] = static_cast<int32_t>(rng.uniformInt(1, 9));
      }
      for (int32_t s = 0; s < capacity; ++s) {
        if (stream.activeFlags()[static_cast<size_t>(s)] == 0) continue;
        ++ticks[static_cast<size_t>(stream.episodeIn(s))];
        if (--remaining[static_cast<size_t>(s)] <= 0) stream.finish(s);
      }
    }
    return ticks;
  };
  const std::vector<int32_t> one = ticksPerEpisode(1);
  EXPECT_EQ(ticksPerEpisode(7), one);
  EXPECT_EQ(ticksPerEpisode(64), one);
  for (int32_t t : one) {
    EXPECT_GE(t, 1);
    EXPECT_LE(t, 9);
  }
}

TEST(EpisodeStream, FillGivesFreeSlotsTheNextEpisodesInOrder) {
  EpisodeStream stream({10, 20, 30, 40, 50}, 3);
  std::span<const int32_t> first = stream.fill();
  EXPECT_EQ(std::vector<int32_t>(first.begin(), first.end()), (std::vector<int32_t>{0, 1, 2}));
  EXPECT_EQ(stream.episodeIn(0), 10);
  EXPECT_EQ(stream.episodeIn(2), 30);
  EXPECT_TRUE(stream.fill().empty());  // nothing free

  const FinishedEpisode f = stream.finish(1);
  EXPECT_EQ(f.episode_id, 20);
  EXPECT_EQ(f.slot, 1);
  EXPECT_EQ(f.finish_index, 0);
  EXPECT_EQ(stream.episodeIn(1), EpisodeStream::kNoEpisode);
  EXPECT_EQ(stream.activeFlags()[1], 0);
  std::span<const int32_t> refill = stream.fill();
  ASSERT_EQ(refill.size(), 1u);
  EXPECT_EQ(refill[0], 1);
  EXPECT_EQ(stream.episodeIn(1), 40);
}

TEST(EpisodeStream, CapacityLargerThanTheDataset) {
  EpisodeStream first(iota(3, 100), 16);
  std::span<const int32_t> filled = first.fill();
  EXPECT_EQ(filled.size(), 3u);
  EXPECT_EQ(first.activeCount(), 3);
  EXPECT_EQ(first.pendingCount(), 0);
  for (int32_t s = 3; s < 16; ++s) EXPECT_EQ(first.episodeIn(s), EpisodeStream::kNoEpisode);

  EpisodeStream stream(iota(3, 100), 16);
  const Drive d = run(stream, 1);
  EXPECT_EQ(d.emitted.size(), 3u);
  EXPECT_TRUE(stream.done());
}

TEST(EpisodeStream, CapacityOneRunsInDatasetOrder) {
  EpisodeStream stream({5, 3, 9, 1}, 1);
  const Drive d = run(stream, 3);
  EXPECT_EQ(d.emitted, (std::vector<int64_t>{5, 3, 9, 1}));
  EXPECT_EQ(d.slots_used, (std::set<int32_t>{0}));
}

TEST(EpisodeStream, SkipsAlreadyDoneIds) {
  const std::vector<int64_t> done = {2, 5, 5, 7, 999};  // 999 is not in the dataset
  EpisodeStream stream(iota(10), 4, done);
  EXPECT_EQ(stream.skippedCount(), 3);
  EXPECT_EQ(stream.total(), 7);
  const Drive d = run(stream, 11);
  std::vector<int64_t> sorted = d.emitted;
  std::sort(sorted.begin(), sorted.end());
  EXPECT_EQ(sorted, (std::vector<int64_t>{0, 1, 3, 4, 6, 8, 9}));
}

TEST(EpisodeStream, EmptyDatasetIsDoneAtOnce) {
  EpisodeStream stream({}, 4);
  EXPECT_TRUE(stream.done());
  EXPECT_TRUE(stream.fill().empty());
  EpisodeStream all_skipped({1, 2}, 4, std::vector<int64_t>{1, 2});
  EXPECT_TRUE(all_skipped.done());
}

TEST(EpisodeStream, RepeatedOrNegativeIdsAreUserErrors) {
  EXPECT_THROW(EpisodeStream({1, 2, 1}, 4), Error);
  EXPECT_THROW(EpisodeStream({1, -2}, 4), Error);
  try {
    EpisodeStream({4, 8, 4}, 2);
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("episode id 4 appears twice"), std::string::npos);
  }
}

TEST(EpisodeStream, FinishedSlotIsReadableInTheCallback) {
  // The callback runs before the slot is cleared, so it can still see what ran there.
  EpisodeStream stream({7, 8}, 2);
  stream.fill();
  int64_t seen = -2;
  stream.onFinish([&](const FinishedEpisode& f) { seen = stream.episodeIn(f.slot); });
  stream.finish(1);
  EXPECT_EQ(seen, 8);
}

using EpisodeStreamDeathTest = ::testing::Test;

TEST_F(EpisodeStreamDeathTest, FinishingAFreeSlotIsAProgrammerError) {
  EpisodeStream stream({1}, 2);
  stream.fill();
  EXPECT_DEATH(stream.finish(1), "internal error");
}

}  // namespace
}  // namespace cow
