// What every harness shares: the input as text, and the one outcome besides success that an
// input may have, a cow::Error (one clear line). Any other exception escapes the harness and
// libFuzzer reports it, like a crash or a sanitizer finding.
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <string_view>

#include "engine/error.hpp"

namespace cow::fuzz {

inline std::string_view asText(const uint8_t* data, size_t size) {
  return {reinterpret_cast<const char*>(data), size};
}

// Runs `read`; a cow::Error is a refused input, fine.
template <class F>
void refusedCleanly(F&& read) {
  try {
    read();
  } catch (const Error&) {
  }
}

// A property of accepted inputs that does not hold is a finding too.
inline void require(bool holds, const char* what) {
  if (!holds) {
    std::fprintf(stderr, "cow fuzz: %s\n", what);
    std::abort();
  }
}

// Two writings of one value must be the same text; else both are shown from where they differ.
inline void requireSameText(const std::string& a, const std::string& b, const char* what) {
  if (a == b) return;
  size_t i = 0;
  while (i < a.size() && i < b.size() && a[i] == b[i]) ++i;
  const size_t from = i < 80 ? 0 : i - 80;
  std::fprintf(stderr, "cow fuzz: %s\n first: ...%s\nsecond: ...%s\n", what,
               a.substr(from, 200).c_str(), b.substr(from, 200).c_str());
  std::abort();
}

// What the project wrote itself must be read back: a cow::Error here is a finding.
template <class F>
auto mustRead(F&& read) {
  try {
    return read();
  } catch (const Error& e) {
    std::fprintf(stderr, "cow fuzz: refused what cow wrote: %s\n", e.what());
    std::abort();
  }
}

}  // namespace cow::fuzz
