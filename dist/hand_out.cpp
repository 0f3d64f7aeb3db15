#include "dist/hand_out.hpp"

#include <algorithm>

#include "engine/error.hpp"

namespace cow::dist {

EpisodeHandOut::EpisodeHandOut(const std::vector<int64_t>& todo, const std::vector<int32_t>& houses,
                               int32_t ranks)
    : house_of_rank_(static_cast<size_t>(ranks), -1),
      remaining_(static_cast<int64_t>(todo.size())),
      ranks_(ranks) {
  COW_ASSERT(ranks_ >= 1 && houses.size() == todo.size());
  for (size_t i = 0; i < todo.size(); ++i) {
    COW_ASSERT(houses[i] >= 0);
    if (static_cast<size_t>(houses[i]) >= left_.size()) left_.resize(houses[i] + size_t{1});
    left_[static_cast<size_t>(houses[i])].push_back(todo[i]);
  }
}

int32_t EpisodeHandOut::houseFor(int32_t rank) const {
  const int32_t current = house_of_rank_[static_cast<size_t>(rank)];
  if (current >= 0 && !left_[static_cast<size_t>(current)].empty()) return current;
  // A house no other rank is on, else the one with the most left (shared from then on); the
  // first in dataset order among equals.
  int32_t best = -1;
  bool best_free = false;
  for (int32_t h = 0; h < static_cast<int32_t>(left_.size()); ++h) {
    const size_t n = left_[static_cast<size_t>(h)].size();
    if (n == 0) continue;
    const bool free =
        std::find(house_of_rank_.begin(), house_of_rank_.end(), h) == house_of_rank_.end();
    if (best < 0 || (free && !best_free) ||
        (free == best_free && n > left_[static_cast<size_t>(best)].size())) {
      best = h;
      best_free = free;
    }
  }
  return best;
}

std::vector<int64_t> EpisodeHandOut::take(int32_t rank, int32_t wanted) {
  COW_ASSERT(rank >= 0 && rank < ranks_);
  if (remaining_ <= 0 || wanted <= 0) return {};
  const int32_t house = houseFor(rank);
  house_of_rank_[static_cast<size_t>(rank)] = house;
  std::deque<int64_t>& left = left_[static_cast<size_t>(house)];
  const int64_t share = std::max<int64_t>(1, (remaining_ + 2 * ranks_ - 1) / (2 * ranks_));
  const int64_t n =
      std::min<int64_t>({static_cast<int64_t>(wanted), share, static_cast<int64_t>(left.size())});
  std::vector<int64_t> ids(left.begin(), left.begin() + n);
  left.erase(left.begin(), left.begin() + n);
  remaining_ -= n;
  return ids;
}

}  // namespace cow::dist
