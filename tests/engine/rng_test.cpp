#include "engine/rng.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <vector>

namespace cow {
namespace {

TEST(SplitMix64, PublishedFirstOutputForSeedZero) {
  uint64_t state = 0;
  EXPECT_EQ(splitMix64(state), 0xE220A8397B1DCDAFull);
  EXPECT_EQ(state, 0x9E3779B97F4A7C15ull);  // the state advances by the golden gamma
}

TEST(Xoshiro256StarStar, ReferenceSequenceFromState1234) {
  // Worked by hand from the reference algorithm: first output rotl(2 * 5, 7) * 9 = 11520; the
  // state update leaves s[1] = 0, so the second output is 0; then s[1] = 262149.
  Rng rng = Rng::fromState({1, 2, 3, 4});
  EXPECT_EQ(rng.next(), 11520u);
  EXPECT_EQ(rng.next(), 0u);
  EXPECT_EQ(rng.next(), 1509978240u);  // rotl(262149 * 5, 7) * 9
}

TEST(Rng, SameSeedSameSequence) {
  Rng a(17, 5, rng_streams::kActuation);
  Rng b(17, 5, rng_streams::kActuation);
  for (int i = 0; i < 1000; ++i) ASSERT_EQ(a.next(), b.next());
  Rng c(99), d(99);
  for (int i = 0; i < 100; ++i) ASSERT_EQ(c.standardNormal(), d.standardNormal());
}

// Fraction of equal outputs over the first n draws of two streams (expected 0).
int equalDraws(Rng a, Rng b, int n) {
  int same = 0;
  for (int i = 0; i < n; ++i) same += a.next() == b.next();
  return same;
}

TEST(Rng, StreamsDifferBySeedEpisodeAndPurpose) {
  const Rng base(1, 0, rng_streams::kActuation);
  EXPECT_EQ(equalDraws(base, Rng(1, 1, rng_streams::kActuation), 100), 0);
  EXPECT_EQ(equalDraws(base, Rng(2, 0, rng_streams::kActuation), 100), 0);
  EXPECT_EQ(equalDraws(base, Rng(1, 0, rng_streams::kSensor), 100), 0);
  // Neighbouring episode ids must not give shifted copies of one sequence.
  std::vector<uint64_t> firsts;
  for (int64_t ep = 0; ep < 1000; ++ep) firsts.push_back(Rng(1, ep, rng_streams::kEpisode).next());
  std::sort(firsts.begin(), firsts.end());
  EXPECT_EQ(std::adjacent_find(firsts.begin(), firsts.end()), firsts.end());
}

TEST(Rng, PurposeNamesAreStable) {
  // FNV-1a 64 of the empty string and of "a" (published test vectors).
  static_assert(rngPurpose("") == 0xCBF29CE484222325ull);
  static_assert(rngPurpose("a") == 0xAF63DC4C8601EC8Cull);
  EXPECT_NE(rng_streams::kActuation, rng_streams::kSensor);
}

TEST(Rng, UniformIsInRangeWithTheRightMoments) {
  Rng rng(2024);
  constexpr int kN = 100000;
  double sum = 0, sum2 = 0;
  float fsum = 0;
  for (int i = 0; i < kN; ++i) {
    const double u = rng.uniform();
    ASSERT_GE(u, 0.0);
    ASSERT_LT(u, 1.0);
    sum += u;
    sum2 += u * u;
    const float f = rng.uniformFloat();
    ASSERT_GE(f, 0.0f);
    ASSERT_LT(f, 1.0f);
    fsum += f;
  }
  const double mean = sum / kN;
  const double var = sum2 / kN - mean * mean;
  // U(0,1): mean 1/2 (std error 0.0009), variance 1/12.
  EXPECT_NEAR(mean, 0.5, 0.005);
  EXPECT_NEAR(var, 1.0 / 12.0, 0.002);
  EXPECT_NEAR(fsum / kN, 0.5, 0.005);
  for (int i = 0; i < 1000; ++i) {
    const double x = rng.uniform(-3.0, 2.0);
    ASSERT_GE(x, -3.0);
    ASSERT_LT(x, 2.0);
  }
}

TEST(Rng, UniformIntCoversTheClosedRangeEvenly) {
  Rng rng(5);
  constexpr int kN = 70000;
  std::vector<int> counts(7, 0);
  for (int i = 0; i < kN; ++i) {
    const int64_t x = rng.uniformInt(-3, 3);
    ASSERT_GE(x, -3);
    ASSERT_LE(x, 3);
    ++counts[static_cast<size_t>(x + 3)];
  }
  // Each of 7 values: expected 10000, std ~93.
  for (int c : counts) EXPECT_NEAR(c, 10000, 500);
  EXPECT_EQ(rng.uniformInt(4, 4), 4);
  // The full int64 range does not overflow.
  const int64_t big = rng.uniformInt(INT64_MIN, INT64_MAX);
  (void)big;
}

TEST(Rng, NormalHasTheRightMomentsAndTails) {
  Rng rng(77);
  constexpr int kN = 100000;
  double sum = 0, sum2 = 0;
  int beyond = 0;
  for (int i = 0; i < kN; ++i) {
    const double z = rng.standardNormal();
    ASSERT_TRUE(std::isfinite(z));
    sum += z;
    sum2 += z * z;
    beyond += std::abs(z) > 1.959964;
  }
  const double mean = sum / kN;
  const double sd = std::sqrt(sum2 / kN - mean * mean);
  EXPECT_NEAR(mean, 0.0, 0.015);  // std error 0.0032
  EXPECT_NEAR(sd, 1.0, 0.01);     // std error 0.0022
  // P(|Z| > 1.96) = 0.05; std error 0.0007.
  EXPECT_NEAR(static_cast<double>(beyond) / kN, 0.05, 0.004);

  double s2 = 0, s22 = 0;
  for (int i = 0; i < kN; ++i) {
    const double x = rng.normal(3.0, 0.5);
    s2 += x;
    s22 += x * x;
  }
  const double m2 = s2 / kN;
  EXPECT_NEAR(m2, 3.0, 0.01);
  EXPECT_NEAR(std::sqrt(s22 / kN - m2 * m2), 0.5, 0.006);
}

TEST(Rng, NormalIsThePolarMethodOverTheUniformStream) {
  // Re-derive each pair from a twin stream with std::log: equal up to log's last bits.
  Rng rng(31, 4, rng_streams::kSensor);
  Rng twin(31, 4, rng_streams::kSensor);
  for (int pair = 0; pair < 1000; ++pair) {
    double u = 0, v = 0, s = 0;
    do {
      u = 2 * twin.uniform() - 1;
      v = 2 * twin.uniform() - 1;
      s = u * u + v * v;
    } while (s >= 1 || s == 0);
    const double scale = std::sqrt(-2 * std::log(s) / s);
    ASSERT_NEAR(rng.standardNormal(), u * scale, 1e-12);
    ASSERT_NEAR(rng.standardNormal(), v * scale, 1e-12);
  }
  EXPECT_EQ(rng.next(), twin.next());  // both consumed the same number of draws
}

TEST(PortableLog, MatchesTheCLibraryToRoundingError) {
  for (double x : {1e-300, 1e-10, 0.001, 0.25, 0.5, 0.7071, 0.9999999, 1.0, 1.0000001, 2.0, 3.14159,
                   10.0, 1e10, 1e300}) {
    const double expect = std::log(x);
    EXPECT_NEAR(portableLog(x), expect, 1e-15 * std::max(1.0, std::abs(expect))) << x;
  }
  EXPECT_EQ(portableLog(1.0), 0.0);
  Rng rng(3);
  for (int i = 0; i < 10000; ++i) {
    const double x = rng.uniform() + 1e-12;
    ASSERT_NEAR(portableLog(x), std::log(x), 2e-15 * std::max(1.0, std::abs(std::log(x)))) << x;
  }
}

}  // namespace
}  // namespace cow
