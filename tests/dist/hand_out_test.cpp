// Rank 0's share-out of episodes: every id once, chunks bounded by what a rank asks for and by
// its share of what is left (so that they shrink toward the end of a run), and each rank kept
// to one house while it lasts, a new one going to a house no other rank is on.
#include "dist/hand_out.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <map>
#include <numeric>
#include <set>
#include <vector>

namespace cow::dist {
namespace {

std::vector<int64_t> ids(int64_t n, int64_t first = 0) {
  std::vector<int64_t> v(static_cast<size_t>(n));
  std::iota(v.begin(), v.end(), first);
  return v;
}

// `per_house` consecutive episodes a house.
std::vector<int32_t> housesOf(int64_t n, int64_t per_house) {
  std::vector<int32_t> h(static_cast<size_t>(n));
  for (int64_t i = 0; i < n; ++i) h[static_cast<size_t>(i)] = static_cast<int32_t>(i / per_house);
  return h;
}

TEST(EpisodeHandOut, EveryIdOnceInChunksThatShrinkTowardTheEnd) {
  const std::vector<int64_t> todo = ids(1000, 7);
  EpisodeHandOut hand_out(todo, housesOf(1000, 1000), 4);  // one house
  std::vector<int64_t> given;
  std::vector<size_t> sizes;
  for (int32_t rank = 0;; rank = (rank + 1) % 4) {
    const int64_t left = hand_out.remaining();
    const std::vector<int64_t> chunk = hand_out.take(rank, 64);
    if (chunk.empty()) break;
    // At most the batch asked for, and at most 1/(2 ranks) of what was left (at least one).
    EXPECT_LE(chunk.size(), 64u);
    EXPECT_LE(static_cast<int64_t>(chunk.size()), std::max<int64_t>(1, (left + 7) / 8));
    EXPECT_EQ(hand_out.remaining(), left - static_cast<int64_t>(chunk.size()));
    sizes.push_back(chunk.size());
    given.insert(given.end(), chunk.begin(), chunk.end());
  }
  EXPECT_EQ(given, todo) << "one house: in dataset order";
  ASSERT_GT(sizes.size(), 20u);
  EXPECT_EQ(sizes.front(), 64u) << "a full batch while much is left";
  EXPECT_EQ(sizes.back(), 1u) << "single episodes at the very end";
  for (size_t i = 1; i < sizes.size(); ++i) EXPECT_LE(sizes[i], sizes[i - 1]) << i;
  for (int32_t rank = 0; rank < 4; ++rank)
    EXPECT_TRUE(hand_out.take(rank, 64).empty()) << "none once all are out";
}

TEST(EpisodeHandOut, EachRankKeepsToAHouseOfItsOwn) {
  // 6 houses of 30 episodes, 3 ranks asking in turn for 8 at a time.
  const std::vector<int32_t> houses = housesOf(180, 30);
  EpisodeHandOut hand_out(ids(180), houses, 3);
  std::map<int32_t, std::set<int32_t>> houses_of_rank;
  std::vector<int64_t> given;
  std::vector<int32_t> first_house(3, -1);
  for (int32_t rank = 0;; rank = (rank + 1) % 3) {
    const std::vector<int64_t> chunk = hand_out.take(rank, 8);
    if (chunk.empty() && hand_out.remaining() == 0) break;
    ASSERT_FALSE(chunk.empty());
    const int32_t house = houses[static_cast<size_t>(chunk.front())];
    for (const int64_t id : chunk) EXPECT_EQ(houses[static_cast<size_t>(id)], house) << id;
    EXPECT_TRUE(std::is_sorted(chunk.begin(), chunk.end()));
    if (first_house[static_cast<size_t>(rank)] < 0) first_house[static_cast<size_t>(rank)] = house;
    houses_of_rank[rank].insert(house);
    given.insert(given.end(), chunk.begin(), chunk.end());
  }
  std::sort(given.begin(), given.end());
  EXPECT_EQ(given, ids(180)) << "every episode once";
  EXPECT_EQ(first_house, (std::vector<int32_t>{0, 1, 2})) << "a house each to start with";
  // Each rank loads its own houses and shares at most the last one or two: far fewer loads
  // than every rank loading every house (18).
  size_t loads = 0;
  for (const auto& [rank, set] : houses_of_rank) loads += set.size();
  EXPECT_LE(loads, 6u + 3u) << "house loads over the ranks";
}

TEST(EpisodeHandOut, OneRankGetsWhatItAsksForAndNothingIsLeftOut) {
  EpisodeHandOut hand_out(ids(10), housesOf(10, 10), 1);
  EXPECT_EQ(hand_out.take(0, 3), (std::vector<int64_t>{0, 1, 2}));
  EXPECT_TRUE(hand_out.take(0, 0).empty()) << "asking for none";
  EXPECT_EQ(hand_out.take(0, 100).size(), 4u) << "half of the 7 left, rounded up";
  EXPECT_EQ(hand_out.take(0, 100), (std::vector<int64_t>{7, 8}));
  EXPECT_EQ(hand_out.take(0, 100), (std::vector<int64_t>{9}));
  EXPECT_TRUE(hand_out.take(0, 100).empty());
  EpisodeHandOut none({}, {}, 3);
  EXPECT_TRUE(none.take(2, 8).empty());
}

}  // namespace
}  // namespace cow::dist
