#include "dist/hand_out.hpp"

#include <algorithm>

#include "engine/error.hpp"

namespace cow::dist {

EpisodeHandOut::EpisodeHandOut(std::vector<int64_t> todo, int32_t ranks)
    : todo_(std::move(todo)), ranks_(ranks) {
  COW_ASSERT(ranks_ >= 1);
}

std::vector<int64_t> EpisodeHandOut::take(int32_t wanted) {
  const int64_t left = remaining();
  if (left <= 0 || wanted <= 0) return {};
  const int64_t share = std::max<int64_t>(1, (left + 2 * ranks_ - 1) / (2 * ranks_));
  const int64_t n = std::min<int64_t>({static_cast<int64_t>(wanted), share, left});
  std::vector<int64_t> ids(todo_.begin() + next_, todo_.begin() + next_ + n);
  next_ += n;
  return ids;
}

}  // namespace cow::dist
