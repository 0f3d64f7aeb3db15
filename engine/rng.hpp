// Random streams that make runs reproducible: every draw of an episode comes from a stream
// seeded by (run seed, episode id, purpose), never by slot, thread or batch size, so the same
// episodes give the same results with any batch size or thread count, on any platform.
// Generator: xoshiro256** (Blackman & Vigna), its state filled by SplitMix64.
#pragma once

#include <array>
#include <cstdint>
#include <string_view>

#include "engine/error.hpp"
#include "engine/hash.hpp"

namespace cow {

// SplitMix64 (Steele, Lea & Flood): advances `state` and returns the next output.
inline uint64_t splitMix64(uint64_t& state) {
  uint64_t z = (state += 0x9E3779B97F4A7C15ull);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

// A stable 64-bit name for a stream's purpose (FNV-1a), so "actuation" means the same stream
// in every build.
constexpr uint64_t rngPurpose(std::string_view name) { return fnv1a(name); }

// The purposes used across the engine; a system with a new kind of draw adds its own here.
namespace rng_streams {
inline constexpr uint64_t kEpisode = rngPurpose("episode");           // start pose, goal choice
inline constexpr uint64_t kActuation = rngPurpose("actuation");       // actuation noise
inline constexpr uint64_t kSensor = rngPurpose("sensor");             // RGB and depth noise
inline constexpr uint64_t kPolicy = rngPurpose("policy");             // exploration tie-breaks
inline constexpr uint64_t kScene = rngPurpose("scene");               // procedural house layout
inline constexpr uint64_t kEpisodeDraw = rngPurpose("episode_draw");  // training env's episodes
}  // namespace rng_streams

// Natural logarithm from IEEE basic operations only (+ - * / and exact scaling), so that it
// gives the same bits everywhere, unlike std::log whose last bit is the C library's choice.
// Defined for x > 0 finite; relative error below 1e-15.
double portableLog(double x);

class Rng {
 public:
  // The stream of one episode for one purpose.
  Rng(uint64_t run_seed, int64_t episode_id, uint64_t purpose);
  // A stream from a single seed (scenes, tests).
  explicit Rng(uint64_t seed);
  // Exactly this xoshiro256** state (reference vectors); must not be all zero.
  static Rng fromState(const std::array<uint64_t, 4>& state);

  // The next 64 random bits.
  uint64_t next() {
    const uint64_t result = rotl(s_[1] * 5, 7) * 9;
    const uint64_t t = s_[1] << 17;
    s_[2] ^= s_[0];
    s_[3] ^= s_[1];
    s_[1] ^= s_[2];
    s_[0] ^= s_[3];
    s_[2] ^= t;
    s_[3] = rotl(s_[3], 45);
    return result;
  }

  // Uniform in [0, 1): the top 53 (double) or 24 (float) bits, every value equally likely.
  double uniform() { return static_cast<double>(next() >> 11) * 0x1.0p-53; }
  float uniformFloat() { return static_cast<float>(next() >> 40) * 0x1.0p-24f; }
  // Uniform in [lo, hi).
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }

  // Uniform integer in [lo, hi], both included, without modulo bias (Lemire's method).
  int64_t uniformInt(int64_t lo, int64_t hi) {
    COW_ASSERT(lo <= hi);
    const uint64_t span = static_cast<uint64_t>(hi) - static_cast<uint64_t>(lo);
    if (span == ~0ull) return static_cast<int64_t>(next());
    const uint64_t n = span + 1;
    unsigned __int128 m = static_cast<unsigned __int128>(next()) * n;
    if (static_cast<uint64_t>(m) < n) {
      const uint64_t threshold = (0 - n) % n;
      while (static_cast<uint64_t>(m) < threshold) m = static_cast<unsigned __int128>(next()) * n;
    }
    return static_cast<int64_t>(static_cast<uint64_t>(lo) + static_cast<uint64_t>(m >> 64));
  }

  // Gaussian (Marsaglia's polar method with portableLog): bit-identical on every platform.
  // Draws come in pairs; the second is kept for the next call.
  double normal(double mean, double std) { return mean + std * standardNormal(); }
  double standardNormal();

  const std::array<uint64_t, 4>& state() const { return s_; }

 private:
  Rng() = default;
  static uint64_t rotl(uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }
  void seed(uint64_t seed);

  std::array<uint64_t, 4> s_{};
  double spare_ = 0;
  int32_t has_spare_ = 0;
};

}  // namespace cow
