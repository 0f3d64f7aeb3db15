#include "engine/threads.hpp"

#include <string>

#include <oneapi/tbb/global_control.h>
#include <oneapi/tbb/info.h>

#include "engine/error.hpp"

namespace cow {

struct ThreadLimit::Control {
  explicit Control(size_t threads)
      : control(tbb::global_control::max_allowed_parallelism, threads) {}
  tbb::global_control control;
};

int32_t hardwareThreads() { return static_cast<int32_t>(tbb::info::default_concurrency()); }

int32_t currentThreadLimit() {
  return static_cast<int32_t>(
      tbb::global_control::active_value(tbb::global_control::max_allowed_parallelism));
}

ThreadLimit::ThreadLimit(int32_t threads) : threads_(threads) {
  if (threads < 0)
    throw Error("--threads",
                "must be 0 (all cores) or a positive count, got " + std::to_string(threads));
  if (threads == 0) {
    threads_ = hardwareThreads();
    return;
  }
  // A limit above the hardware is allowed: TBB then oversubscribes, which tests use.
  control_ = std::make_unique<Control>(static_cast<size_t>(threads_));
}

ThreadLimit::~ThreadLimit() = default;

}  // namespace cow
