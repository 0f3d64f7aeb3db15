// Rank 0's share-out of a run's episodes: the next ids on request, in chunks that shrink as the
// run nears its end (guided self-scheduling), so that a rank holding long episodes does not keep
// the others waiting at the end. A rank keeps to one house while it has episodes left (loading a
// house costs about a second), and a new one goes to a house no other rank is on when there is
// one. No MPI here: the ranks' requests reach it through dist/mpi_peers.cpp.
#pragma once

#include <cstdint>
#include <deque>
#include <vector>

namespace cow::dist {

class EpisodeHandOut {
 public:
  // `todo`: the episode ids still to run, in dataset order; `houses`: the house of each (any
  // small non-negative numbers: equal for episodes of one house); `ranks`: the processes asking.
  EpisodeHandOut(const std::vector<int64_t>& todo, const std::vector<int32_t>& houses,
                 int32_t ranks);

  // The next ids for `rank`, which wants up to `wanted` (its batch): at most wanted, at most a
  // 1/(2 ranks) share of what is left (at least one), all of one house, in dataset order within
  // it; none once all are out.
  std::vector<int64_t> take(int32_t rank, int32_t wanted);

  int64_t remaining() const { return remaining_; }

 private:
  int32_t houseFor(int32_t rank) const;

  std::vector<std::deque<int64_t>> left_;  // per house, the ids not handed out
  std::vector<int32_t> house_of_rank_;     // the house each rank is on, -1 for none yet
  int64_t remaining_ = 0;
  int32_t ranks_;
};

}  // namespace cow::dist
