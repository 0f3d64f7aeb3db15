// Compiled with -ffp-contract=off (engine/CMakeLists.txt): a fused multiply-add would change
// the last bits of portableLog and standardNormal on machines that have one.
#include "engine/rng.hpp"

#include <cmath>

namespace cow {

Rng::Rng(uint64_t run_seed, int64_t episode_id, uint64_t purpose) {
  // Each input goes through the mixer before the next is folded in, so nearby seeds, ids and
  // purposes give unrelated streams.
  uint64_t h = run_seed;
  uint64_t k = splitMix64(h);
  h = k ^ static_cast<uint64_t>(episode_id);
  k = splitMix64(h);
  h = k ^ purpose;
  seed(splitMix64(h));
}

Rng::Rng(uint64_t seed_value) { seed(seed_value); }

Rng Rng::fromState(const std::array<uint64_t, 4>& state) {
  COW_ASSERT((state[0] | state[1] | state[2] | state[3]) != 0);
  Rng r;
  r.s_ = state;
  return r;
}

void Rng::seed(uint64_t seed_value) {
  // SplitMix64 never yields four zero outputs in a row, so the state is valid.
  uint64_t sm = seed_value;
  for (uint64_t& w : s_) w = splitMix64(sm);
  has_spare_ = 0;
}

double portableLog(double x) {
  COW_ASSERT(x > 0 && std::isfinite(x));
  int e = 0;
  double m = std::frexp(x, &e);  // exact: x = m * 2^e, m in [0.5, 1)
  constexpr double kSqrtHalf = 0.70710678118654752440;
  if (m < kSqrtHalf) {
    m *= 2;  // exact
    --e;
  }
  // m in [sqrt(1/2), sqrt(2)): log m = 2 atanh(f), f = (m - 1) / (m + 1), |f| < 0.1716.
  const double f = (m - 1) / (m + 1);
  const double f2 = f * f;
  // Odd series of atanh up to f^23 (Horner, coefficients 1/k): the next term is below 2^-60
  // relative.
  static constexpr double kInverseOdd[] = {1.0 / 1,  1.0 / 3,  1.0 / 5,  1.0 / 7,
                                           1.0 / 9,  1.0 / 11, 1.0 / 13, 1.0 / 15,
                                           1.0 / 17, 1.0 / 19, 1.0 / 21, 1.0 / 23};
  double series = kInverseOdd[11];
  for (int k = 10; k >= 0; --k) series = series * f2 + kInverseOdd[k];
  const double log_m = 2 * f * series;
  // ln 2 split so that e * kLn2Hi is exact for |e| < 2^11.
  constexpr double kLn2Hi = 6.93147180369123816490e-01;
  constexpr double kLn2Lo = 1.90821492927058770002e-10;
  const double de = static_cast<double>(e);
  return de * kLn2Hi + (log_m + de * kLn2Lo);
}

double Rng::standardNormal() {
  if (has_spare_) {
    has_spare_ = 0;
    return spare_;
  }
  double u = 0, v = 0, s = 0;
  do {
    u = 2 * uniform() - 1;
    v = 2 * uniform() - 1;
    s = u * u + v * v;
  } while (s >= 1 || s == 0);
  // sqrt is correctly rounded by IEEE 754, so it is as portable as + - * /.
  const double scale = std::sqrt(-2 * portableLog(s) / s);
  spare_ = v * scale;
  has_spare_ = 1;
  return u * scale;
}

}  // namespace cow
