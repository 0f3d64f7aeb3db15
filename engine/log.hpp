// Run-log messages on stderr, one line each, prefixed with their level. Warnings name the
// thing they are about ("Scopia#lamp: texture missing, using Kd").
#pragma once

#include <string_view>

namespace cow {

enum class LogLevel { kQuiet = 0, kWarning = 1, kInfo = 2 };

void setLogLevel(LogLevel level);
LogLevel logLevel();
void logWarning(std::string_view message);
void logInfo(std::string_view message);

}  // namespace cow
