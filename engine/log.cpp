#include "engine/log.hpp"

#include <atomic>
#include <cstdio>
#include <mutex>

namespace cow {
namespace {
std::atomic<LogLevel> g_level{LogLevel::kInfo};
std::mutex g_mutex;  // keeps lines from different threads whole

void emit(const char* prefix, std::string_view message) {
  std::lock_guard lock(g_mutex);
  std::fprintf(stderr, "%s%.*s\n", prefix, static_cast<int>(message.size()), message.data());
}
}  // namespace

void setLogLevel(LogLevel level) { g_level = level; }
LogLevel logLevel() { return g_level; }
void logWarning(std::string_view message) {
  if (g_level >= LogLevel::kWarning) emit("warning: ", message);
}
void logInfo(std::string_view message) {
  if (g_level >= LogLevel::kInfo) emit("", message);
}

}  // namespace cow
