// A scoped limit on the worker threads of every tbb::parallel_for in the process (--threads):
// while a ThreadLimit lives, at most `threads` threads run parallel work.
#pragma once

#include <cstdint>
#include <memory>

namespace cow {

// Threads TBB would use with no limit (the process's CPU affinity).
int32_t hardwareThreads();
// Threads parallel work may use now, with every live limit applied.
int32_t currentThreadLimit();

class ThreadLimit {
 public:
  // threads = 0: no limit of its own (every hardware thread, or an enclosing limit). Negative:
  // cow::Error naming --threads.
  explicit ThreadLimit(int32_t threads);
  ~ThreadLimit();
  ThreadLimit(const ThreadLimit&) = delete;
  ThreadLimit& operator=(const ThreadLimit&) = delete;

  // The limit this object asked for (hardwareThreads() for 0).
  int32_t threads() const { return threads_; }

 private:
  struct Control;  // the tbb::global_control, kept out of this header
  int32_t threads_;
  std::unique_ptr<Control> control_;
};

}  // namespace cow
