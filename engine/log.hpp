// Run-log messages on stderr, one line each, prefixed with their level. Warnings name the
// thing they are about ("Scopia#lamp: texture missing, using Kd"). Long loops pace their
// progress lines with a ProgressClock.
#pragma once

#include <chrono>
#include <string_view>

namespace cow {

enum class LogLevel { kQuiet = 0, kWarning = 1, kInfo = 2 };

void setLogLevel(LogLevel level);
LogLevel logLevel();
void logWarning(std::string_view message);
void logInfo(std::string_view message);

// Paces the progress lines of a long loop: due() is true at most once a period, the first time
// one period after construction (a loop that ends sooner prints nothing).
class ProgressClock {
 public:
  explicit ProgressClock(std::chrono::milliseconds period = std::chrono::seconds(5))
      : period_(period), last_(std::chrono::steady_clock::now()) {}
  bool due() {
    const auto now = std::chrono::steady_clock::now();
    if (now - last_ < period_) return false;
    last_ = now;
    return true;
  }

 private:
  std::chrono::milliseconds period_;
  std::chrono::steady_clock::time_point last_;
};

}  // namespace cow
