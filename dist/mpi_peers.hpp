// `mpirun -np N cow eval ...` (or srun): one batched Evaluator per rank over one run. Rank 0 is
// the writer: a coordinator thread there hands out episode chunks on request (EpisodeHandOut),
// receives every finished episode's result line and writes it (io/evaluation.cpp), and stops
// every rank when one fails or is interrupted. Results never depend on the number of ranks:
// an episode's outcome depends only on its id.
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "dist/hand_out.hpp"
#include "io/evaluation.hpp"

namespace cow::dist {

// MPI initialized for the process's lifetime (threads: rank 0's coordinator is the one thread
// that calls MPI while the main thread evaluates).
class MpiSession {
 public:
  MpiSession();
  ~MpiSession();
  MpiSession(const MpiSession&) = delete;
  MpiSession& operator=(const MpiSession&) = delete;
  int32_t rank() const { return rank_; }
  int32_t size() const { return size_; }

 private:
  int32_t rank_ = 0, size_ = 1;
};

// The message kinds between the ranks (MPI tags).
enum class Message : int {
  kTake = 1,      // rank -> 0: int32 wanted
  kChunk = 2,     // 0 -> rank: int64 ids (none: the run is handed out)
  kResult = 3,    // rank -> 0: one episodes.jsonl line
  kFailed = 4,    // rank -> 0: the error that ended it, one line
  kFinished = 5,  // rank -> 0: int32 signal (0: ran dry or was stopped)
  kStop = 6,      // 0 -> rank: int32 exit code; the last message a rank receives
};

class MpiPeers final : public EvaluationPeers {
 public:
  explicit MpiPeers(const MpiSession& session);
  ~MpiPeers() override;

  bool writer() const override { return rank_ == 0; }
  std::string agree(const std::string& error) override;
  void serve(const std::vector<int64_t>& todo, const std::vector<int32_t>& houses,
             std::function<void(const std::string& line)> deliver) override;
  std::vector<int64_t> take(int32_t wanted) override;
  void send(const std::string& line) override;
  int stopping() override;
  std::string finish(const std::string& error, int signal) override;

 private:
  void coordinate();  // rank 0's coordinator thread, until every other rank has finished

  int32_t rank_, size_;
  int64_t bytes_sent_ = 0;  // by this rank, reported to rank 0 at its end
  // Rank 0.
  std::unique_ptr<EpisodeHandOut> hand_out_;
  std::mutex hand_out_mutex_;
  std::function<void(const std::string&)> deliver_;
  std::thread coordinator_;
  std::atomic<int> stop_code_{0};  // set once: the code every rank ends with
  std::string first_failure_;      // the coordinator's, read after it joined
  // Other ranks.
  bool stop_received_ = false;
  int received_stop_code_ = 0;
};

}  // namespace cow::dist
