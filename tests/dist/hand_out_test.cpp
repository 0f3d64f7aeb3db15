// Rank 0's share-out of episodes: every id once and in order, chunks bounded by what a rank asks
// for and by its share of what is left, so that they shrink toward the end of a run.
#include "dist/hand_out.hpp"

#include <gtest/gtest.h>

#include <numeric>
#include <vector>

namespace cow::dist {
namespace {

std::vector<int64_t> ids(int64_t n, int64_t first = 0) {
  std::vector<int64_t> v(static_cast<size_t>(n));
  std::iota(v.begin(), v.end(), first);
  return v;
}

TEST(EpisodeHandOut, EveryIdOnceInOrderInChunksThatShrinkTowardTheEnd) {
  const std::vector<int64_t> todo = ids(1000, 7);
  EpisodeHandOut hand_out(todo, 4);
  std::vector<int64_t> given;
  std::vector<size_t> sizes;
  while (true) {
    const int64_t left = hand_out.remaining();
    const std::vector<int64_t> chunk = hand_out.take(64);
    if (chunk.empty()) break;
    // At most the batch asked for, and at most 1/(2 ranks) of what was left (at least one).
    EXPECT_LE(chunk.size(), 64u);
    EXPECT_LE(static_cast<int64_t>(chunk.size()), std::max<int64_t>(1, (left + 7) / 8));
    EXPECT_EQ(hand_out.remaining(), left - static_cast<int64_t>(chunk.size()));
    sizes.push_back(chunk.size());
    given.insert(given.end(), chunk.begin(), chunk.end());
  }
  EXPECT_EQ(given, todo);
  ASSERT_GT(sizes.size(), 20u);
  EXPECT_EQ(sizes.front(), 64u) << "a full batch while much is left";
  EXPECT_EQ(sizes.back(), 1u) << "single episodes at the very end";
  for (size_t i = 1; i < sizes.size(); ++i) EXPECT_LE(sizes[i], sizes[i - 1]) << i;
  EXPECT_TRUE(hand_out.take(64).empty()) << "none once all are out";
}

TEST(EpisodeHandOut, OneRankGetsWhatItAsksForAndNothingIsLeftOut) {
  EpisodeHandOut hand_out(ids(10), 1);
  EXPECT_EQ(hand_out.take(3), (std::vector<int64_t>{0, 1, 2}));
  EXPECT_TRUE(hand_out.take(0).empty()) << "asking for none";
  EXPECT_EQ(hand_out.take(100).size(), 4u) << "half of the 7 left, rounded up";
  EXPECT_EQ(hand_out.take(100), (std::vector<int64_t>{7, 8}));
  EXPECT_EQ(hand_out.take(100), (std::vector<int64_t>{9}));
  EXPECT_TRUE(hand_out.take(100).empty());
  EpisodeHandOut none({}, 3);
  EXPECT_TRUE(none.take(8).empty());
}

}  // namespace
}  // namespace cow::dist
