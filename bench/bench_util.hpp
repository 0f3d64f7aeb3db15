// Small pieces the benchmark programs share: a wall clock and the batch-size list argument.
#pragma once

#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <optional>
#include <vector>

namespace cow::bench {

inline double now() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

// "1,16,64,256" -> {1, 16, 64, 256}; nullopt (after a message naming `program`) when malformed.
inline std::optional<std::vector<int32_t>> parseBatchList(const char* program, const char* text) {
  std::vector<int32_t> batches;
  for (const char* p = text; *p != 0;) {
    char* end = nullptr;
    const long b = std::strtol(p, &end, 10);
    if (end == p || b < 1 || b > 4096) {
      std::fprintf(stderr, "%s: bad batch list '%s'\n", program, text);
      return std::nullopt;
    }
    batches.push_back(static_cast<int32_t>(b));
    p = *end == ',' ? end + 1 : end;
  }
  return batches;
}

}  // namespace cow::bench
