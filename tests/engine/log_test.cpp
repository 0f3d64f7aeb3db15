// The progress clock of long loops: silent before its first period, then once a period.
#include "engine/log.hpp"

#include <gtest/gtest.h>

#include <chrono>
#include <thread>

namespace cow {
namespace {

TEST(ProgressClock, IsDueOncePerPeriodAndNotBeforeTheFirst) {
  ProgressClock clock(std::chrono::milliseconds(200));
  EXPECT_FALSE(clock.due()) << "a loop that ends sooner prints nothing";
  std::this_thread::sleep_for(std::chrono::milliseconds(220));
  EXPECT_TRUE(clock.due());
  EXPECT_FALSE(clock.due()) << "once, then not until the next period";
  std::this_thread::sleep_for(std::chrono::milliseconds(220));
  EXPECT_TRUE(clock.due());
}

}  // namespace
}  // namespace cow
