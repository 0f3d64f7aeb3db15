// The sensor noise step: after render, each frame drawn this tick gets the noise of a real RGB-D
// camera, in place (kRgb, kDepth), from its slot's sensor stream. The noise of a frame depends
// only on (run seed, episode id, step), never on the slot, the thread or the batch.
//
// RGB, habitat-sim's GaussianNoiseModel: v' = trunc(255 * clamp(v / 255 + intensity * n, 0, 1)),
// computed as clamp(v + floor(255 * intensity * n), 0, 255) in 16-bit fixed point.
// Depth, a structured-light sensor, per pixel:
// - lateral: the reading comes from a pixel jittered by round(s_L * n) (at most 3 px) in x and y
//   (n the quantile of a 16-bit draw),
//   s_L Nguyen et al.'s 0.8 px of a Kinect (585 px focal length) in this camera's pixels, so
//   noise appears at depth edges only;
// - axial: + s_z(z) * n metres, s_z = 0.0012 + 0.0019 (z - 0.4)^2 (Nguyen et al. 2012, for
//   surfaces up to 60 degrees from the optical axis);
// - quantized in disparity as the Redwood model does: z' = 281.04 / round(281.04 / z)
//   (35.130 disparity units, eighths);
// - no reading (0) outside [depth_min_m, depth_max_m], with probability depth_dropout, and where
//   nothing was hit.
// Both std are multiplied by depth_scale. The other n are N(0, 1), each from a 16-bit draw u by
// inverse CDF: n = Q((u + 0.5) / 2^16), Q fitted by a line on each segment of 512 draws (of 8 in
// the outermost 512 of each tail), mirrored so that n is exactly symmetric (|n| < 4.32).
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <span>

#include "components/camera.hpp"
#include "engine/config.hpp"
#include "engine/table.hpp"

namespace cow {

// The standard normal quantile (Acklam's rational approximation, relative error below 1.2e-9),
// computed with portableLog and sqrt only, so the same bits everywhere. p in (0, 1).
double standardNormalQuantile(double p);
// The N(0, 1) value of a 16-bit draw, as the depth noise uses it (the RGB noise uses the same
// interpolation, scaled by 255 * intensity before it is rounded).
float standardNormalOfDraw(uint16_t u);

// The depth model's parts, unscaled.
float axialNoiseStd(float z_m);                  // metres
float lateralNoisePixels(const Camera& camera);  // pixels of `camera`
float quantizeDisparity(float z_m);              // metres; 0 beyond the farthest level

// The nearest depth_min_m with depth noise: every reading nearer than 281.04 / 65535 m would
// have more disparity units than 16 bits hold.
inline constexpr float kNearestDepthMinM = 0.005f;
// A frame the depth noise gave holds only 0 (no reading) and 281.04 / u for a whole u in
// 1..65535, so it is held in 16 bits as those u (0 for 0) and read back with the same bits:
// failure_check keeps the previous frame so. Encoding returns false when a value of `depth` is
// not such a reading (the frame did not come from the noise).
bool disparityUnitsOfReadings(const float* depth, uint16_t* units, size_t n);
void readingsOfDisparityUnits(const uint16_t* units, float* depth, size_t n);

// Throws cow::Error("sensor_noise", ...) unless depth_min_m < depth_max_m and, with depth noise,
// depth_min_m >= kNearestDepthMinM.
void checkSensorNoiseConfig(const SensorNoiseConfig& config);

// Adds kSensorRng, and kCleanRgb / kCleanDepth when the config keeps the clean frame (kDepth must
// be there; kCleanRgb only with kRgb). A table without kRgb gets depth noise only, the same as
// with it.
void addSensorNoiseColumns(const SensorNoiseConfig& config, Table& table);
// Seeds a slot's sensor stream from (run_seed, episode_id, rng_streams::kSensor).
void resetSensorNoise(Table& table, int32_t slot, uint64_t run_seed, int64_t episode_id);

// The kernels: AVX-512 where the CPU has it, else portable C++, the same bits either way. Forcing
// the portable ones is for tests and benchmarks; the choice is read at each call.
void setPortableSensorNoiseKernels(bool portable);
const char* sensorNoiseKernelName();  // "avx512" or "portable"

class SensorNoiseSystem {
 public:
  SensorNoiseSystem(const SensorNoiseConfig& config, const Camera& camera);  // checked
  ~SensorNoiseSystem();
  SensorNoiseSystem(const SensorNoiseSystem&) = delete;
  SensorNoiseSystem& operator=(const SensorNoiseSystem&) = delete;

  // Whether it draws anything (RGB or depth noise is on).
  bool enabled() const;
  // Adds the noise to every slot with only[s] != 0 (empty: every active slot, kActive; absent:
  // all), copying the clean frame first when the config keeps it. Per-thread row buffers are
  // allocated on first use and kept.
  void run(Table& table, std::span<const int32_t> only = {});

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace cow
