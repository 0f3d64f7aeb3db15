#include "engine/threads.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <thread>

#include <oneapi/tbb/parallel_for.h>

#include "engine/error.hpp"

namespace cow {
namespace {

// The most tasks seen running at once in a parallel_for whose bodies wait a little.
int32_t peakConcurrency() {
  std::atomic<int32_t> running{0}, peak{0};
  tbb::parallel_for(0, 64, [&](int) {
    const int32_t now = ++running;
    int32_t p = peak.load();
    while (now > p && !peak.compare_exchange_weak(p, now)) {
    }
    std::this_thread::sleep_for(std::chrono::microseconds(500));
    --running;
  });
  return peak.load();
}

TEST(ThreadLimit, OneThreadRunsSerially) {
  ThreadLimit limit(1);
  EXPECT_EQ(limit.threads(), 1);
  EXPECT_EQ(currentThreadLimit(), 1);
  EXPECT_EQ(peakConcurrency(), 1);
}

TEST(ThreadLimit, LimitIsScoped) {
  const int32_t before = currentThreadLimit();
  {
    ThreadLimit limit(3);
    EXPECT_EQ(currentThreadLimit(), 3);
    // Over-subscribing two cores with 3 threads is allowed; the peak never exceeds the limit.
    EXPECT_LE(peakConcurrency(), 3);
  }
  EXPECT_EQ(currentThreadLimit(), before);
}

TEST(ThreadLimit, ZeroMeansNoLimitOfItsOwn) {
  ThreadLimit outer(2);
  ThreadLimit all(0);
  EXPECT_EQ(all.threads(), hardwareThreads());
  EXPECT_EQ(currentThreadLimit(), 2);  // the enclosing limit still holds
  EXPECT_GE(hardwareThreads(), 1);
}

TEST(ThreadLimit, NegativeIsAUserError) {
  try {
    ThreadLimit limit(-1);
    FAIL();
  } catch (const Error& e) {
    EXPECT_EQ(e.where(), "--threads");
  }
}

}  // namespace
}  // namespace cow
