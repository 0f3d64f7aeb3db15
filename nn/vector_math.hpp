// Elementwise functions as polynomials that the compiler vectorizes inside a loop (libm's do not).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>

namespace cow::nn {

// exp(x), relative error ~2e-7; x is clamped to [-87, 88], where exp stays a normal float.
inline float expPolynomial(float x) {
  const float v = std::min(std::max(x, -87.0f), 88.0f);
  const float k = std::nearbyint(v * 1.44269504f);
  const float r = (v - k * 0.693359375f) + k * 2.12194440e-4f;
  float p = 1.9875691500e-4f;
  p = p * r + 1.3981999507e-3f;
  p = p * r + 8.3334519073e-3f;
  p = p * r + 4.1665795894e-2f;
  p = p * r + 1.6666665459e-1f;
  p = p * r + 5.0000001201e-1f;
  p = p * r * r + r + 1.0f;
  const int32_t bits = (static_cast<int32_t>(k) + 127) << 23;
  float scale;
  std::memcpy(&scale, &bits, 4);
  return p * scale;
}

// CLIP's quick GELU: x * sigmoid(1.702 x).
inline float quickGelu(float x) { return x / (1.0f + expPolynomial(-1.702f * x)); }

}  // namespace cow::nn
