// Rank 0's share-out of a run's episodes: the next ids on request, in dataset order, in chunks
// that shrink as the run nears its end (guided self-scheduling), so that a rank holding long
// episodes does not keep the others waiting at the end. No MPI here: the ranks' requests reach
// it through dist/mpi_peers.cpp, and bench/hand_out measures it alone.
#pragma once

#include <cstdint>
#include <vector>

namespace cow::dist {

class EpisodeHandOut {
 public:
  // `todo`: the episode ids still to run; `ranks`: the processes asking (at least 1).
  EpisodeHandOut(std::vector<int64_t> todo, int32_t ranks);

  // The next ids for a rank that wants up to `wanted` (its free slots and batch): at most
  // wanted, at most a 1/(2 ranks) share of what is left (at least one), none once all are out.
  std::vector<int64_t> take(int32_t wanted);

  int64_t remaining() const { return static_cast<int64_t>(todo_.size()) - next_; }

 private:
  std::vector<int64_t> todo_;
  int64_t next_ = 0;
  int32_t ranks_;
};

}  // namespace cow::dist
