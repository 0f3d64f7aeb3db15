// 64-bit FNV-1a: stable names for RNG streams, cache folders and run fingerprints, the same in
// every build and on every machine.
#pragma once

#include <cstdint>
#include <string_view>

namespace cow {

inline constexpr uint64_t kFnvOffset = 0xCBF29CE484222325ull;
inline constexpr uint64_t kFnvPrime = 0x100000001B3ull;

// Continues hash `h` over `bytes` (start from kFnvOffset).
constexpr uint64_t fnv1a(std::string_view bytes, uint64_t h = kFnvOffset) {
  for (const char c : bytes) {
    h ^= static_cast<uint8_t>(c);
    h *= kFnvPrime;
  }
  return h;
}

}  // namespace cow
