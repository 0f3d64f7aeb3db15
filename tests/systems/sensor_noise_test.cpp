#include "systems/sensor_noise.hpp"

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <numeric>
#include <vector>

#include "components/episode.hpp"
#include "components/observation.hpp"
#include "components/sensor_noise.hpp"
#include "engine/error.hpp"

namespace cow {
namespace {

// The standard normal CDF from the C library's erfc: the reference the model is checked against.
double normalCdf(double x) { return 0.5 * std::erfc(-x / std::sqrt(2.0)); }

Camera cameraOf(int32_t width, int32_t height, float hfov_deg = 90.0f) {
  Camera c;
  c.width = width;
  c.height = height;
  c.hfov_rad = hfov_deg * 3.14159265358979f / 180.0f;
  return c;
}

// A table of `capacity` slots with the camera's images, every slot active, each slot's sensor
// stream that of episode 100 + slot.
struct Frames {
  Camera camera;
  SensorNoiseConfig config;
  Table table;

  Frames(const Camera& c, const SensorNoiseConfig& noise, int32_t capacity = 1, bool rgb = true)
      : camera(c), config(noise), table(capacity) {
    for (int32_t& a : table.add(kActive)) a = 1;
    if (rgb) table.add(kRgb, {c.height, c.width, 3});
    table.add(kDepth, {c.height, c.width});
    addSensorNoiseColumns(config, table);
    for (int32_t s = 0; s < capacity; ++s) resetSensorNoise(table, s, 7, 100 + s);
  }
  std::span<uint8_t> rgb(int32_t s = 0) { return table.slot(kRgb, s); }
  std::span<float> depth(int32_t s = 0) { return table.slot(kDepth, s); }
};

struct Moments {
  double mean = 0, std = 0;
};
template <typename T>
Moments momentsOf(const std::vector<T>& v) {
  double sum = 0, sum_sq = 0;
  for (T x : v) {
    sum += static_cast<double>(x);
    sum_sq += static_cast<double>(x) * static_cast<double>(x);
  }
  const double n = static_cast<double>(v.size());
  return {sum / n, std::sqrt(std::max(0.0, sum_sq / n - (sum / n) * (sum / n)))};
}

SensorNoiseConfig rgbOnly(float intensity) {
  SensorNoiseConfig c;
  c.rgb = true;
  c.rgb_intensity = intensity;
  return c;
}

SensorNoiseConfig depthOnly() {
  SensorNoiseConfig c;
  c.depth = true;
  return c;
}

TEST(SensorNoise, DrawsMapToTheStandardNormal) {
  for (double p : {1e-6, 0.001, 0.02, 0.1, 0.3, 0.5, 0.77, 0.975, 0.99, 0.9999})
    EXPECT_NEAR(normalCdf(standardNormalQuantile(p)), p, 1e-9 * std::max(1.0, 1 / p)) << p;
  EXPECT_NEAR(standardNormalQuantile(0.975), 1.959963984540054, 1e-8);
  // Every 16-bit draw: its value is the quantile of its midpoint, up to the interpolation, which
  // is coarsest where Q bends most (the outer 1.6% of draws, and most the 8 outermost of each
  // tail).
  std::vector<float> n(65536);
  double worst_central = 0, worst_tails = 0, worst_outermost = 0;
  for (uint32_t u = 0; u < n.size(); ++u) {
    n[u] = standardNormalOfDraw(static_cast<uint16_t>(u));
    const double error = std::abs(n[u] - standardNormalQuantile((u + 0.5) / 65536.0));
    const uint32_t from_edge = std::min(u, 65535 - u);
    double& w = from_edge < 8 ? worst_outermost : from_edge < 1024 ? worst_tails : worst_central;
    w = std::max(w, error);
  }
  EXPECT_LT(worst_central, 6e-3);
  EXPECT_LT(worst_tails, 0.03);
  EXPECT_LT(worst_outermost, 0.25);
  // So the draws' distribution is the normal's: the fraction at or below x is Phi(x).
  for (double x : {-3.5, -3.0, -2.5, -2.0, -1.0, -0.3, 0.0, 0.5, 1.5, 2.2, 3.0}) {
    const auto below = std::count_if(n.begin(), n.end(), [&](float v) { return v <= x; });
    EXPECT_NEAR(static_cast<double>(below) / 65536.0, normalCdf(x), 1.5e-4) << x;
  }
  const Moments m = momentsOf(n);
  EXPECT_EQ(m.mean, 0.0);  // mirrored halves
  EXPECT_NEAR(m.std, 1.0, 1e-3);
  EXPECT_GT(n.back(), 4.0);  // the tails reach Q(1 - 0.5 / 2^16) = 4.32, nearly
}

// habitat-sim's model over a flat wall of one value: the reference moments of
// trunc(clamp(v + 255 * intensity * n, 0, 255)) from the normal CDF, level by level.
Moments rgbModel(int value, double intensity) {
  const double s = 255 * intensity;
  double mean = 0, second = 0;
  for (int k = 0; k <= 255; ++k) {
    // trunc gives k for v + s n in [k, k + 1); 255 takes everything from 255 up, 0 everything
    // below 1.
    const double lo = k == 0 ? -1e300 : (k - value) / s;
    const double hi = k == 255 ? 1e300 : (k + 1 - value) / s;
    const double p = normalCdf(hi) - normalCdf(lo);
    mean += p * k;
    second += p * k * k;
  }
  return {mean, std::sqrt(second - mean * mean)};
}

TEST(SensorNoise, RgbOverAFlatWallMatchesHabitatsGaussianModel) {
  for (const auto& [value, intensity] : {std::pair{128, 0.1f}, {20, 0.1f}, {240, 0.2f}}) {
    Frames f(cameraOf(224, 224), rgbOnly(intensity));
    SensorNoiseSystem noise(f.config, f.camera);
    std::vector<uint8_t> seen;
    for (int frame = 0; frame < 3; ++frame) {
      for (uint8_t& v : f.rgb()) v = static_cast<uint8_t>(value);
      noise.run(f.table);
      seen.insert(seen.end(), f.rgb().begin(), f.rgb().end());
    }
    const Moments got = momentsOf(seen), want = rgbModel(value, intensity);
    EXPECT_NEAR(got.mean, want.mean, 0.05 * want.std) << value;
    EXPECT_NEAR(got.std, want.std, 0.05 * want.std) << value;
    EXPECT_GT(want.std, 20);  // the noise is really there
  }
}

// The depth model over a flat wall at z (no jitter effect, no dropout): the reference moments
// of quantize(z + s_z n), summed over disparity levels with the normal CDF.
Moments depthModel(double z, double scale) {
  const double s = scale * axialNoiseStd(static_cast<float>(z));
  constexpr double kUnits = 281.04;  // disparity eighths per metre (35.130 * 8)
  double mean = 0, second = 0, mass = 0;
  for (int k = 1; k < 100000; ++k) {
    // quantize gives kUnits / k for z' in (kUnits / (k + 0.5), kUnits / (k - 0.5)).
    const double lo = kUnits / (k + 0.5), hi = kUnits / (k - 0.5);
    const double p = normalCdf((hi - z) / s) - normalCdf((lo - z) / s);
    const double level = kUnits / k;
    mean += p * level;
    second += p * level * level;
    mass += p;
  }
  EXPECT_NEAR(mass, 1.0, 1e-9);
  return {mean, std::sqrt(second - mean * mean)};
}

TEST(SensorNoise, DepthOverAFlatWallMatchesTheAxialAndQuantizationModel) {
  for (const auto& [z, scale] : {std::pair{1.0f, 1.0f}, {2.5f, 1.0f}, {4.0f, 2.0f}}) {
    SensorNoiseConfig config = depthOnly();
    config.depth_dropout = 0;
    config.depth_scale = scale;
    Frames f(cameraOf(224, 224), config);
    SensorNoiseSystem noise(f.config, f.camera);
    std::vector<float> seen;
    for (int frame = 0; frame < 3; ++frame) {
      for (float& d : f.depth()) d = z;
      noise.run(f.table);
      seen.insert(seen.end(), f.depth().begin(), f.depth().end());
    }
    const Moments got = momentsOf(seen), want = depthModel(z, scale);
    EXPECT_NEAR(got.mean, want.mean, 0.05 * want.std) << z;
    EXPECT_NEAR(got.std, want.std, 0.05 * want.std) << z;
    // Axial noise grows with the square of range: metres of spread, not millimetres, at 4 m.
    EXPECT_GT(want.std, 0.5 * scale * axialNoiseStd(z)) << z;
  }
}

TEST(SensorNoise, DepthDropsOutAtTheConfiguredRateAndOutsideItsRange) {
  SensorNoiseConfig config = depthOnly();
  config.depth_dropout = 0.05f;
  Frames f(cameraOf(224, 224), config);
  SensorNoiseSystem noise(f.config, f.camera);
  int64_t zeros = 0, pixels = 0;
  for (int frame = 0; frame < 4; ++frame) {
    for (float& d : f.depth()) d = 2.0f;
    noise.run(f.table);
    for (float d : f.depth()) zeros += d == 0.0f;
    pixels += static_cast<int64_t>(f.depth().size());
  }
  EXPECT_NEAR(static_cast<double>(zeros) / static_cast<double>(pixels), 0.05, 0.05 * 0.05);

  // Too near, too far and nothing hit give no reading; the range ends are the config's.
  config.depth_dropout = 0;
  config.depth_min_m = 0.3f;
  config.depth_max_m = 6.0f;
  Frames g(cameraOf(64, 48), config);
  SensorNoiseSystem ranged(g.config, g.camera);
  const std::span<float> d = g.depth();
  for (size_t i = 0; i < d.size(); ++i)
    d[i] = i % 4 == 0 ? 0.2f : i % 4 == 1 ? 9.0f : i % 4 == 2 ? 0.0f : 1.5f;
  ranged.run(g.table);
  for (size_t i = 0; i < d.size(); ++i) {
    if (i % 4 == 3) {
      EXPECT_NEAR(d[i], 1.5f, 0.05f) << i;
    } else {
      EXPECT_EQ(d[i], 0.0f) << i;
    }
  }
}

TEST(SensorNoise, LateralJitterMovesReadingsAcrossEdgesOnly) {
  // 1024 px at 90 degrees: a 512 px focal length, so Nguyen's 0.8 Kinect pixels are 0.70 here.
  const Camera camera = cameraOf(1024, 128);
  const float s = lateralNoisePixels(camera);
  EXPECT_NEAR(s, 0.8f * 512.0f / 585.0f, 1e-5f);
  SensorNoiseConfig config = depthOnly();
  config.depth_dropout = 0;
  Frames f(camera, config);
  SensorNoiseSystem noise(f.config, f.camera);
  // Vertical stripes 32 px wide, alternately 1 m and 3 m: each pixel's distance to the nearest
  // edge (in the direction of the other stripe) is known.
  constexpr int kStripe = 32;
  const auto nearOf = [&](int x) { return (x / kStripe) % 2 == 0; };
  std::vector<int64_t> crossed(kStripe / 2, 0), total(kStripe / 2, 0);
  for (int frame = 0; frame < 4; ++frame) {
    for (int y = 0; y < camera.height; ++y)
      for (int x = 0; x < camera.width; ++x)
        f.depth()[static_cast<size_t>(y * camera.width + x)] = nearOf(x) ? 1.0f : 3.0f;
    noise.run(f.table);
    for (int y = 0; y < camera.height; ++y)
      for (int x = kStripe; x < camera.width - kStripe; ++x) {
        const int in = x % kStripe;
        // Pixels from an edge: 1 for the one beside it. Only the right edge of each stripe
        // counts on the right half, the left edge on the left half.
        const int from_edge = in < kStripe / 2 ? in + 1 : kStripe - in;
        const float d = f.depth()[static_cast<size_t>(y * camera.width + x)];
        const bool other = nearOf(x) ? d > 2.0f : d < 2.0f;
        crossed[static_cast<size_t>(from_edge - 1)] += other;
        ++total[static_cast<size_t>(from_edge - 1)];
      }
  }
  // A reading crosses when the jitter toward the edge reaches it: round(s n) >= from_edge.
  for (int e = 1; e <= 3; ++e) {
    const double want = 1 - normalCdf((e - 0.5) / s);
    const double got = static_cast<double>(crossed[static_cast<size_t>(e - 1)]) /
                       static_cast<double>(total[static_cast<size_t>(e - 1)]);
    if (e < 3) {
      EXPECT_NEAR(got, want, 0.05 * want + 1e-3) << e;
    } else {
      // Beyond 3 px the jitter is clamped: the third pixel takes every draw from 2.5 s up.
      EXPECT_NEAR(got, want, 0.5 * want + 2e-4) << e;
    }
  }
  for (size_t e = 3; e < crossed.size(); ++e) EXPECT_EQ(crossed[e], 0) << e + 1;
  EXPECT_GT(crossed[0], total[0] / 5);  // a fifth of the edge pixels read the other side
}

TEST(SensorNoise, ZeroScaleLeavesOnlyTheDisparityQuantization) {
  SensorNoiseConfig config = depthOnly();
  config.depth_scale = 0;
  config.depth_dropout = 0;
  Frames f(cameraOf(40, 30), config);
  SensorNoiseSystem noise(f.config, f.camera);
  std::vector<float> clean(f.depth().size());
  for (size_t i = 0; i < clean.size(); ++i) clean[i] = 0.5f + 0.01f * static_cast<float>(i % 700);
  std::copy(clean.begin(), clean.end(), f.depth().begin());
  noise.run(f.table);
  for (size_t i = 0; i < clean.size(); ++i) {
    const float units = std::nearbyint(281.04f / clean[i]);
    ASSERT_EQ(f.depth()[i], 281.04f / units) << i;
    // Half a disparity eighth at most, |1/z - 1/z'| <= 0.5 / 281.04: an error growing with the
    // square of range.
    const double z = clean[i], zq = f.depth()[i];
    EXPECT_LE(std::abs(zq - z), 0.5 * z * zq / 281.04 * (1 + 1e-5)) << i;
  }
  EXPECT_EQ(quantizeDisparity(600.0f), 0.0f);  // beyond the farthest level: no reading
}

// Every disparity level, 281.04 / u for u in 1..65535, and no reading (0) are held in 16 bits and
// read back with the same bits; so is a noisy frame; a clean frame is refused.
TEST(SensorNoise, ReadingsAreHeldInSixteenBitsOfDisparityWithTheirBits) {
  for (bool portable : {false, true}) {  // both kernels, with tails (41 x 333 pixels, 1)
    setPortableSensorNoiseKernels(portable);
    std::vector<uint16_t> units(65536);
    std::iota(units.begin(), units.end(), uint16_t{0});
    std::vector<float> readings(units.size());
    readingsOfDisparityUnits(units.data(), readings.data(), units.size());
    EXPECT_EQ(readings[0], 0.0f);
    for (size_t u = 1; u < units.size(); ++u) {
      ASSERT_EQ(readings[u], 281.04f / static_cast<float>(u)) << u;
      ASSERT_EQ(quantizeDisparity(readings[u]), readings[u]) << u;  // each a level of the noise
    }
    std::vector<uint16_t> back(units.size(), 7);
    ASSERT_TRUE(disparityUnitsOfReadings(readings.data(), back.data(), readings.size()));
    EXPECT_EQ(back, units);

    SensorNoiseConfig config = depthOnly();
    config.depth_min_m = kNearestDepthMinM;
    Frames f(cameraOf(333, 41, 32.0f), config);
    for (size_t i = 0; i < f.depth().size(); ++i)
      f.depth()[i] = 0.004f + static_cast<float>(i % 997) * 0.011f;  // 4 mm to 11 m
    std::vector<uint16_t> frame(f.depth().size());
    EXPECT_FALSE(disparityUnitsOfReadings(f.depth().data(), frame.data(), frame.size()));
    SensorNoiseSystem(f.config, f.camera).run(f.table);
    ASSERT_TRUE(disparityUnitsOfReadings(f.depth().data(), frame.data(), frame.size()));
    std::vector<float> read(frame.size());
    readingsOfDisparityUnits(frame.data(), read.data(), frame.size());
    EXPECT_EQ(std::memcmp(read.data(), f.depth().data(), read.size() * sizeof(float)), 0);
    EXPECT_GT(std::count(read.begin(), read.end(), 0.0f), 0) << "dropped and out-of-range readings";

    // One value that is not a reading among 32 that are, in a vector's lanes or the tail.
    for (float not_reading : {1.0f, -1.0f, 1e-3f, 1e30f, std::nanf("")})
      for (size_t at : {5u, 31u}) {
        std::vector<float> values(32, 281.04f / 100.0f);
        values[at] = not_reading;
        std::vector<uint16_t> u(values.size());
        EXPECT_FALSE(disparityUnitsOfReadings(values.data(), u.data(), at + 1))
            << not_reading << " at " << at;
      }
  }
  setPortableSensorNoiseKernels(false);
}

// Runs `frames` noisy frames of episode `episode` in slot `slot` of a `capacity`-slot table
// with `threads` threads; returns the last frame's RGB and depth of that slot.
// The camera is 333 px wide at 32 degrees (0.79 px of lateral std, the full 3 px ring): rows
// that are not a multiple of the vector width.
std::pair<std::vector<uint8_t>, std::vector<float>> noisyFrames(int32_t capacity, int32_t slot,
                                                                int64_t episode, int threads) {
  tbb::global_control limit(tbb::global_control::max_allowed_parallelism, threads);
  SensorNoiseConfig config = depthOnly();
  config.rgb = true;
  Frames f(cameraOf(333, 41, 32.0f), config, capacity);
  resetSensorNoise(f.table, slot, 7, episode);
  SensorNoiseSystem noise(f.config, f.camera);
  for (int frame = 0; frame < 3; ++frame) {
    for (int32_t s = 0; s < capacity; ++s) {
      const std::span<uint8_t> rgb = f.rgb(s);
      for (size_t i = 0; i < rgb.size(); ++i) rgb[i] = static_cast<uint8_t>(i * 7 + frame);
      const std::span<float> depth = f.depth(s);
      for (size_t i = 0; i < depth.size(); ++i)
        depth[i] = 0.5f + static_cast<float>((i / 5 + frame) % 13) * 0.3f;
    }
    noise.run(f.table);
  }
  return {std::vector<uint8_t>(f.rgb(slot).begin(), f.rgb(slot).end()),
          std::vector<float>(f.depth(slot).begin(), f.depth(slot).end())};
}

TEST(SensorNoise, AFramesNoiseFollowsItsEpisodeNotItsSlotBatchOrThreads) {
  const auto reference = noisyFrames(1, 0, 42, 1);
  EXPECT_EQ(noisyFrames(16, 11, 42, 2), reference);
  EXPECT_EQ(noisyFrames(5, 3, 42, 1), reference);
  const auto other = noisyFrames(1, 0, 43, 2);
  EXPECT_NE(other.first, reference.first);
  EXPECT_NE(other.second, reference.second);
  // The portable kernels give the same bits as the AVX-512 ones (where the CPU has them).
  setPortableSensorNoiseKernels(true);
  const auto portable = noisyFrames(3, 1, 42, 2);
  setPortableSensorNoiseKernels(false);
  EXPECT_EQ(portable, reference) << sensorNoiseKernelName();
  // Some readings came from a jittered pixel: the depth pattern changes every 5 pixels.
  EXPECT_GT(lateralNoisePixels(cameraOf(333, 41, 32.0f)), 0.75f);
}

TEST(SensorNoise, OnlyTheChosenSlotsAreTouchedAndTheCleanFrameIsKeptOnRequest) {
  SensorNoiseConfig config = depthOnly();
  config.rgb = true;
  config.keep_clean = true;
  Frames f(cameraOf(32, 24), config, 3);
  for (int32_t s = 0; s < 3; ++s) {
    for (uint8_t& v : f.rgb(s)) v = 100;
    for (float& d : f.depth(s)) d = 2.0f;
  }
  SensorNoiseSystem noise(f.config, f.camera);
  const std::vector<int32_t> only = {1, 0, 1};
  noise.run(f.table, only);
  for (int32_t s = 0; s < 3; ++s) {
    const auto rgb = f.rgb(s);
    const auto depth = f.depth(s);
    const int64_t changed =
        std::count_if(rgb.begin(), rgb.end(), [](uint8_t v) { return v != 100; });
    if (only[static_cast<size_t>(s)] != 0) {
      EXPECT_GT(changed, static_cast<int64_t>(rgb.size()) / 2) << s;
      for (uint8_t v : f.table.slot(kCleanRgb, s)) ASSERT_EQ(v, 100);
      for (float d : f.table.slot(kCleanDepth, s)) ASSERT_EQ(d, 2.0f);
      EXPECT_NE(std::vector<float>(depth.begin(), depth.end()),
                std::vector<float>(depth.size(), 2.0f));
    } else {
      EXPECT_EQ(changed, 0) << s;
      for (float d : depth) ASSERT_EQ(d, 2.0f);
    }
  }
}

// A table without kRgb (nothing reads colour) gets the same depth noise: the colour's draws
// are still taken from the slot's stream.
TEST(SensorNoise, WithoutRgbTheDepthNoiseIsTheSame) {
  SensorNoiseConfig config = depthOnly();
  config.rgb = true;
  config.keep_clean = true;
  const Camera camera = cameraOf(64, 48, 40.0f);
  Frames coloured(camera, config, 2), plain(camera, config, 2, false);
  EXPECT_FALSE(plain.table.has(kCleanRgb.name));
  EXPECT_TRUE(plain.table.has(kCleanDepth.name));
  SensorNoiseSystem noise(config, camera);
  for (int frame = 0; frame < 3; ++frame) {
    for (Frames* f : {&coloured, &plain}) {
      for (int32_t s = 0; s < 2; ++s) {
        const std::span<float> depth = f->depth(s);
        for (size_t i = 0; i < depth.size(); ++i)
          depth[i] = 0.6f + static_cast<float>((i / 3 + frame) % 11) * 0.25f;
      }
      noise.run(f->table);
    }
    const std::span<const float> a = coloured.table.get(kDepth), b = plain.table.get(kDepth);
    ASSERT_TRUE(std::equal(a.begin(), a.end(), b.begin())) << frame;
  }
  // The noise did change the depth: the test compares noisy frames.
  const std::span<const float> clean = plain.table.slot(kCleanDepth, 0);
  const std::span<const float> noisy = plain.table.slot(kDepth, 0);
  EXPECT_FALSE(std::equal(clean.begin(), clean.end(), noisy.begin()));
}

TEST(SensorNoise, ARangeThatIsEmptyIsRefused) {
  SensorNoiseConfig config = depthOnly();
  config.depth_min_m = 5;
  config.depth_max_m = 5;
  try {
    SensorNoiseSystem noise(config, cameraOf(8, 8));
    FAIL() << "accepted an empty range";
  } catch (const Error& e) {
    EXPECT_EQ(std::string(e.what()), "sensor_noise: depth_min_m (5) must be below depth_max_m (5)");
  }
  SensorNoiseConfig off;
  EXPECT_FALSE(SensorNoiseSystem(off, cameraOf(8, 8)).enabled());
}

TEST(SensorNoise, ANearestReadingBeyondSixteenBitsOfDisparityIsRefused) {
  SensorNoiseConfig config = depthOnly();
  config.depth_min_m = 0.001f;
  try {
    SensorNoiseSystem noise(config, cameraOf(8, 8));
    FAIL() << "accepted readings nearer than 16 bits of disparity hold";
  } catch (const Error& e) {
    EXPECT_EQ(std::string(e.what()),
              "sensor_noise: depth_min_m (0.001) must be at least 0.005 with depth noise: nearer "
              "readings have more disparity units than 16 bits hold");
  }
  config.depth = false;  // without depth noise the range is not read
  EXPECT_NO_THROW(SensorNoiseSystem(config, cameraOf(8, 8)));
}

}  // namespace
}  // namespace cow
