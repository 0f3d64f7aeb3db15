#include "systems/sensor_noise.hpp"

#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <vector>

#include "components/episode.hpp"
#include "components/observation.hpp"
#include "components/sensor_noise.hpp"
#include "engine/error.hpp"
#include "engine/rng.hpp"
#include "engine/trace.hpp"

#if defined(__x86_64__)
#include <immintrin.h>
#define COW_NOISE_AVX512 1
#define COW_AVX512_TARGET __attribute__((target("avx512f,avx512bw")))
#else
#define COW_NOISE_AVX512 0
#endif

namespace cow {
namespace {

constexpr int kMaxShift = 3;                   // pixels of lateral jitter, at most
constexpr float kKinectFocalPx = 585.0f;       // Nguyen et al.'s Kinect, 640 px wide
constexpr float kKinectLateralPx = 0.8f;       // their lateral std, near the optical axis
constexpr float kDisparityPerMetre = 281.04f;  // Redwood: 35.130 disparity units of 1/8
constexpr float kNearestUnitDepth = kDisparityPerMetre / 65535.0f;  // 16 bits of units

// Eight xoshiro256** streams stepped side by side, seeded from the slot's stream for each frame:
// the compiler turns the lanes into one vector, eight words per step.
struct LaneBits {
  alignas(64) std::array<uint64_t, 8> s0, s1, s2, s3;

  explicit LaneBits(Rng& source) {
    for (std::array<uint64_t, 8>* w : {&s0, &s1, &s2, &s3})
      for (uint64_t& x : *w) x = source.next();
    for (size_t l = 0; l < 8; ++l)
      if ((s0[l] | s1[l] | s2[l] | s3[l]) == 0) s0[l] = 1;  // xoshiro's one invalid state
  }
};

static inline uint64_t rotl(uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }

// Fills out[0, 8 * blocks): lane l's words land at l, l + 8, l + 16, ...
void fillLaneBitsPortable(LaneBits& g, uint64_t* out, size_t blocks) {
  for (size_t b = 0; b < blocks; ++b) {
    for (size_t l = 0; l < 8; ++l) {
      out[8 * b + l] = rotl(g.s1[l] * 5, 7) * 9;
      const uint64_t t = g.s1[l] << 17;
      g.s2[l] ^= g.s0[l];
      g.s3[l] ^= g.s1[l];
      g.s1[l] ^= g.s2[l];
      g.s0[l] ^= g.s3[l];
      g.s2[l] ^= t;
      g.s3[l] = rotl(g.s3[l], 45);
    }
  }
}

// The normal draws, in 16-bit fixed point, 32 per vector op and no gather: a 16-bit draw u gives
// n = Q((u + 0.5) / 2^16) (Q the normal quantile), a line on each segment of 512 draws, of 8
// within the outermost 512 of each tail. Draws are mirrored (u and 65535 - u give n and -n), so
// the noise is exactly symmetric and the tables cover the lower half.
constexpr int kKnotBits = 9;  // 64 central segments of 512 draws in the lower half
constexpr int kTailBits = 3;  // 64 tail segments of 8 draws in the lowest 512
struct NormalTables {
  // Segment start (a) and rise (b) of scale * n in units of 2^-frac_bits.
  alignas(64) std::array<int16_t, 64> a{}, b{}, tail_a{}, tail_b{};
  int frac_bits = 0;
  float unit = 0;  // 2^-frac_bits
};

NormalTables normalTables(double scale) {
  NormalTables t;
  const double deepest = -standardNormalQuantile(0.5 / 65536.0);  // 4.32
  t.frac_bits = 14;  // as fine as 16 bits allow for the largest scale * n
  while (t.frac_bits > 0 && std::ldexp(scale * deepest, t.frac_bits) > 32000.0) --t.frac_bits;
  t.unit = std::ldexp(1.0f, -t.frac_bits);
  // Each segment's line is the least-squares fit of Q over its draws (not the chord through its
  // knots, which lies on one side of the bending Q): the errors cancel within the segment, so
  // the fraction of draws below any value stays the normal's.
  const auto fit = [&](uint32_t from, uint32_t bits, int16_t& a, int16_t& b) {
    const uint32_t count = 1u << bits;
    double st = 0, sn = 0, stt = 0, stn = 0;
    for (uint32_t i = 0; i < count; ++i) {
      const double t_i = static_cast<double>(i) / count;
      const double n = standardNormalQuantile((from + i + 0.5) / 65536.0);
      st += t_i;
      sn += n;
      stt += t_i * t_i;
      stn += t_i * n;
    }
    const double slope = (count * stn - st * sn) / (count * stt - st * st);
    const double start = (sn - slope * st) / count;
    a = static_cast<int16_t>(std::lround(std::ldexp(scale * start, t.frac_bits)));
    b = static_cast<int16_t>(std::lround(std::ldexp(scale * slope, t.frac_bits)));
  };
  for (uint32_t c = 0; c < 64; ++c) {
    fit(c << kKnotBits, kKnotBits, t.a[c], t.b[c]);
    fit(c << kTailBits, kTailBits, t.tail_a[c], t.tail_b[c]);
  }
  return t;
}

const NormalTables& unitNormal() {
  static const NormalTables t = normalTables(1.0);
  return t;
}

// vpmulhrsw: round(x * y / 2^15).
inline int mulHighRounded(int x, int y) { return (x * y + 0x4000) >> 15; }

// scale * n(u) in units of 2^-frac_bits.
inline int fixedNormal(const NormalTables& t, uint16_t u) {
  const bool upper = u >= 0x8000;
  const uint32_t m = upper ? 0xFFFFu - u : u;
  const uint32_t segment = m >> kKnotBits;
  int a = t.a[segment], b = t.b[segment];
  auto f = static_cast<int>((m & ((1u << kKnotBits) - 1)) << (15 - kKnotBits));
  if (segment == 0) {
    const uint32_t j = m >> kTailBits;
    a = t.tail_a[j];
    b = t.tail_b[j];
    f = static_cast<int>((m & ((1u << kTailBits) - 1)) << (15 - kTailBits));
  }
  const int v = a + mulHighRounded(b, f);
  return upper ? -v : v;
}

// What a frame's noise needs, from the config and the camera.
struct Model {
  bool rgb = false, depth = false, keep_clean = false;
  NormalTables rgb_noise;  // scaled by 255 * intensity
  float axial_scale = 0;
  float lateral_px = 0;
  int shift = 0;  // ring radius: rows and columns a reading may come from
  // The jitter of a 16-bit draw u is -shift + #{k : u >= jitter_from[k]}, k < 2 * shift:
  // round(lateral_px * n(u)) clamped to the ring, n(u) the quantile of (u + 0.5) / 2^16.
  std::array<uint32_t, 2 * kMaxShift> jitter_from{};
  float depth_min = 0, depth_max = 0;
  uint32_t dropout_below = 0;  // a pixel drops out when its 16-bit dropout draw is below
};

struct ThreadBuffers {
  std::vector<uint64_t> bits;
  std::vector<float> ring;  // (2 * shift + 1) clean depth rows
};

constexpr size_t kRgbWordsPerChunk = 512;  // 2048 channel values per refill: L1-sized

// Every kernel exists twice, portable and AVX-512, doing the same IEEE operations in the same
// order (the file is built without contraction), so both give the same bits.

// habitat-sim adds 255 * intensity * n to a value v and truncates the clamped sum to a byte:
// v + floor(255 * intensity * n), clamped (`t` scaled by 255 * intensity).
void addRgbNoisePortable(const NormalTables& t, const uint16_t* bits, uint8_t* v, size_t count) {
  for (size_t i = 0; i < count; ++i) {
    const int step = fixedNormal(t, bits[i]) >> t.frac_bits;  // arithmetic shift: floor
    v[i] = static_cast<uint8_t>(std::min(std::max(v[i] + step, 0), 255));
  }
}

// One row of depth. `bits` holds four planes of 16-bit draws, `width` each: x jitter, y jitter,
// axial noise, dropout. The clean row y + dy starts at ring[row_offset[dy + shift]] (rows
// clamped at the image's edges).
struct DepthRow {
  const NormalTables* normal;  // unit scale
  const uint16_t* bits;
  const float* ring;
  const int32_t* row_offset;
  int width;
  float* out;
};

inline float depthReading(const Model& m, const DepthRow& r, int x) {
  const uint16_t* bits = r.bits;
  const int w = r.width, shift = m.shift;
  const auto jitter = [&](uint16_t draw) {
    int j = -shift;
    for (int k = 0; k < 2 * shift; ++k) j += draw >= m.jitter_from[static_cast<size_t>(k)];
    return j;
  };
  const int sx = std::min(std::max(x + jitter(bits[x]), 0), w - 1);
  const float d = r.ring[r.row_offset[jitter(bits[w + x]) + shift] + sx];
  const float e = d - 0.4f;
  const float std_z = m.axial_scale * (0.0012f + 0.0019f * e * e);  // axialNoiseStd
  const float n = static_cast<float>(fixedNormal(*r.normal, bits[2 * w + x])) * r.normal->unit;
  const float noisy = d + std_z * n;
  const float units = std::nearbyint(kDisparityPerMetre / noisy);  // quantizeDisparity
  const float z = kDisparityPerMetre / std::max(units, 1.0f);
  const bool none = !(d > 0) || !(units >= 1) || z < m.depth_min || z > m.depth_max ||
                    bits[3 * w + x] < m.dropout_below;
  return none ? 0.0f : z;
}

void addDepthNoisePortable(const Model& m, const DepthRow& r, int from) {
  for (int x = from; x < r.width; ++x) r.out[x] = depthReading(m, r, x);
}

// The 16-bit disparity units of a frame of readings (sensor_noise.hpp): a reading z = K / u gives
// K / z within 0.02 of u, so truncating K / z + 0.5 finds u, and reading u back proves it.
bool disparityUnitsPortable(const float* depth, uint16_t* units, size_t n, size_t from) {
  bool readings = true;
  for (size_t i = from; i < n; ++i) {
    const float z = depth[i];
    uint16_t u = 0;
    if (z >= kNearestUnitDepth) u = static_cast<uint16_t>(kDisparityPerMetre / z + 0.5f);
    readings &= (u != 0 ? kDisparityPerMetre / static_cast<float>(u) : 0.0f) == z;
    units[i] = u;
  }
  return readings;
}

void readingsOfUnitsPortable(const uint16_t* units, float* depth, size_t n, size_t from) {
  for (size_t i = from; i < n; ++i)
    depth[i] = units[i] != 0 ? kDisparityPerMetre / static_cast<float>(units[i]) : 0.0f;
}

#if COW_NOISE_AVX512
// GCC 12 warns about the intrinsics' own undefined pass-through operands.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
COW_AVX512_TARGET void fillLaneBitsAvx512(LaneBits& g, uint64_t* out, size_t blocks) {
  __m512i s0 = _mm512_load_si512(g.s0.data()), s1 = _mm512_load_si512(g.s1.data());
  __m512i s2 = _mm512_load_si512(g.s2.data()), s3 = _mm512_load_si512(g.s3.data());
  for (size_t b = 0; b < blocks; ++b) {
    const __m512i x5 = _mm512_add_epi64(s1, _mm512_slli_epi64(s1, 2));
    const __m512i r = _mm512_rol_epi64(x5, 7);
    _mm512_storeu_si512(out + 8 * b, _mm512_add_epi64(r, _mm512_slli_epi64(r, 3)));
    const __m512i t = _mm512_slli_epi64(s1, 17);
    s2 = _mm512_xor_si512(s2, s0);
    s3 = _mm512_xor_si512(s3, s1);
    s1 = _mm512_xor_si512(s1, s2);
    s0 = _mm512_xor_si512(s0, s3);
    s2 = _mm512_xor_si512(s2, t);
    s3 = _mm512_rol_epi64(s3, 45);
  }
  _mm512_store_si512(g.s0.data(), s0);
  _mm512_store_si512(g.s1.data(), s1);
  _mm512_store_si512(g.s2.data(), s2);
  _mm512_store_si512(g.s3.data(), s3);
}

// fixedNormal of 32 draws at once: the tables live in registers, 64 entries in two.
struct NormalTablesAvx512 {
  __m512i a0, a1, b0, b1, tail_a0, tail_a1, tail_b0, tail_b1;

  COW_AVX512_TARGET explicit NormalTablesAvx512(const NormalTables& t)
      : a0(_mm512_load_si512(t.a.data())),
        a1(_mm512_load_si512(t.a.data() + 32)),
        b0(_mm512_load_si512(t.b.data())),
        b1(_mm512_load_si512(t.b.data() + 32)),
        tail_a0(_mm512_load_si512(t.tail_a.data())),
        tail_a1(_mm512_load_si512(t.tail_a.data() + 32)),
        tail_b0(_mm512_load_si512(t.tail_b.data())),
        tail_b1(_mm512_load_si512(t.tail_b.data() + 32)) {}

  COW_AVX512_TARGET __m512i operator()(__m512i u) const {
    const __m512i zero = _mm512_setzero_si512();
    const __mmask32 upper = _mm512_movepi16_mask(u);
    const __m512i m = _mm512_xor_si512(u, _mm512_srai_epi16(u, 15));  // 0xFFFF - u when upper
    const __m512i segment = _mm512_srli_epi16(m, kKnotBits);
    const __mmask32 tail = _mm512_cmpeq_epi16_mask(segment, zero);
    const __m512i j = _mm512_srli_epi16(m, kTailBits);  // its low 6 bits index the tail
    __m512i a = _mm512_permutex2var_epi16(a0, segment, a1);
    __m512i b = _mm512_permutex2var_epi16(b0, segment, b1);
    __m512i f = _mm512_slli_epi16(_mm512_and_si512(m, _mm512_set1_epi16((1 << kKnotBits) - 1)),
                                  15 - kKnotBits);
    a = _mm512_mask_mov_epi16(a, tail, _mm512_permutex2var_epi16(tail_a0, j, tail_a1));
    b = _mm512_mask_mov_epi16(b, tail, _mm512_permutex2var_epi16(tail_b0, j, tail_b1));
    f = _mm512_mask_mov_epi16(
        f, tail,
        _mm512_slli_epi16(_mm512_and_si512(m, _mm512_set1_epi16((1 << kTailBits) - 1)),
                          15 - kTailBits));
    const __m512i v = _mm512_add_epi16(a, _mm512_mulhrs_epi16(b, f));
    return _mm512_mask_sub_epi16(v, upper, zero, v);
  }
};

COW_AVX512_TARGET void addRgbNoiseAvx512(const NormalTables& t, const uint16_t* bits, uint8_t* v,
                                         size_t count) {
  const NormalTablesAvx512 normal(t);
  const __m512i zero = _mm512_setzero_si512();
  const __m128i frac_bits = _mm_cvtsi32_si128(t.frac_bits);
  size_t i = 0;
  for (; i + 32 <= count; i += 32) {
    const __m512i step = _mm512_sra_epi16(normal(_mm512_loadu_si512(bits + i)), frac_bits);
    const __m512i value =
        _mm512_cvtepu8_epi16(_mm256_loadu_si256(reinterpret_cast<const __m256i*>(v + i)));
    const __m512i x = _mm512_max_epi16(_mm512_add_epi16(value, step), zero);
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(v + i), _mm512_cvtusepi16_epi8(x));
  }
  addRgbNoisePortable(t, bits + i, v + i, count - i);
}

// The depth kernel's constants, in registers for the whole row (read through `m` in the loop they
// would be loaded again each time: the row's stores might alias them).
struct DepthConstantsAvx512 {
  __m512i row_offsets, last, dropout_below, lanes;
  __m512i zero_from, zero_to;  // draws in [zero_from, zero_to) do not jitter
  __m512i jitter_from[2 * kMaxShift];
  __m512 axial_scale, depth_min, depth_max, unit;
  int shift;
  const int32_t* row_offset;
};

COW_AVX512_TARGET inline __m512i drawsAt(const uint16_t* bits) {
  return _mm512_cvtepu16_epi32(_mm256_loadu_si256(reinterpret_cast<const __m256i*>(bits)));
}

COW_AVX512_TARGET inline __m512i jitterAvx512(const DepthConstantsAvx512& c, __m512i draw) {
  __m512i j = _mm512_set1_epi32(-c.shift);
  for (int k = 0; k < 2 * c.shift; ++k)
    j = _mm512_mask_add_epi32(j, _mm512_cmp_epu32_mask(draw, c.jitter_from[k], _MM_CMPINT_NLT), j,
                              _mm512_set1_epi32(1));
  return j;
}

// 16 readings from x on, `n` their axial draws' normal values (unit scale, fixed point).
COW_AVX512_TARGET inline void depthReadingsAvx512(const DepthConstantsAvx512& c, const DepthRow& r,
                                                  int x, __m256i n_fixed) {
  constexpr int kNearest = _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC;
  const int w = r.width;
  const __m512i draw_x = drawsAt(r.bits + x), draw_y = drawsAt(r.bits + w + x);
  const __m512i span = _mm512_sub_epi32(c.zero_to, c.zero_from);
  const __mmask16 still =
      _mm512_cmp_epu32_mask(_mm512_sub_epi32(draw_x, c.zero_from), span, _MM_CMPINT_LT) &
      _mm512_cmp_epu32_mask(_mm512_sub_epi32(draw_y, c.zero_from), span, _MM_CMPINT_LT);
  __m512 d;
  if (still == 0xFFFF) {
    d = _mm512_loadu_ps(r.ring + c.row_offset[c.shift] + x);  // no pixel jittered: the row itself
  } else {
    const __m512i dx = jitterAvx512(c, draw_x), dy = jitterAvx512(c, draw_y);
    const __m512i column = _mm512_add_epi32(_mm512_set1_epi32(x), c.lanes);
    const __m512i sx = _mm512_min_epi32(
        _mm512_max_epi32(_mm512_add_epi32(column, dx), _mm512_setzero_si512()), c.last);
    const __m512i row = _mm512_add_epi32(dy, _mm512_set1_epi32(c.shift));
    const __m512i at = _mm512_add_epi32(_mm512_permutexvar_epi32(row, c.row_offsets), sx);
    d = _mm512_i32gather_ps(at, r.ring, 4);
  }
  const __m512 k = _mm512_set1_ps(kDisparityPerMetre), one = _mm512_set1_ps(1.0f);
  const __m512 e = _mm512_sub_ps(d, _mm512_set1_ps(0.4f));
  const __m512 e2 = _mm512_mul_ps(_mm512_mul_ps(_mm512_set1_ps(0.0019f), e), e);
  const __m512 std_z = _mm512_mul_ps(c.axial_scale, _mm512_add_ps(_mm512_set1_ps(0.0012f), e2));
  const __m512 n = _mm512_mul_ps(_mm512_cvtepi32_ps(_mm512_cvtepi16_epi32(n_fixed)), c.unit);
  const __m512 noisy = _mm512_add_ps(d, _mm512_mul_ps(std_z, n));
  const __m512 units = _mm512_roundscale_ps(_mm512_div_ps(k, noisy), kNearest);
  const __m512 z = _mm512_div_ps(k, _mm512_max_ps(units, one));
  __mmask16 reading = _mm512_cmp_ps_mask(d, _mm512_setzero_ps(), _CMP_GT_OQ);
  reading &= _mm512_cmp_ps_mask(units, one, _CMP_GE_OQ);
  reading &= _mm512_cmp_ps_mask(z, c.depth_min, _CMP_GE_OQ);
  reading &= _mm512_cmp_ps_mask(z, c.depth_max, _CMP_LE_OQ);
  reading &= _mm512_cmp_epu32_mask(drawsAt(r.bits + 3 * w + x), c.dropout_below, _MM_CMPINT_NLT);
  _mm512_storeu_ps(r.out + x, _mm512_maskz_mov_ps(reading, z));
}

COW_AVX512_TARGET void addDepthNoiseAvx512(const Model& m, const DepthRow& r) {
  const int w = r.width;
  DepthConstantsAvx512 c;
  alignas(64) int32_t offsets[16] = {};
  for (int i = 0; i < 2 * m.shift + 1; ++i) offsets[i] = r.row_offset[i];
  c.row_offsets = _mm512_load_si512(offsets);
  c.row_offset = r.row_offset;
  c.last = _mm512_set1_epi32(w - 1);
  c.lanes = _mm512_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
  c.dropout_below = _mm512_set1_epi32(static_cast<int>(m.dropout_below));
  c.shift = m.shift;
  for (size_t k = 0; k < 2 * kMaxShift; ++k)
    c.jitter_from[k] = _mm512_set1_epi32(static_cast<int>(m.jitter_from[k]));
  const auto shift = static_cast<size_t>(m.shift);
  c.zero_from = _mm512_set1_epi32(shift == 0 ? 0 : static_cast<int>(m.jitter_from[shift - 1]));
  c.zero_to = _mm512_set1_epi32(shift == 0 ? 0x10000 : static_cast<int>(m.jitter_from[shift]));
  c.axial_scale = _mm512_set1_ps(m.axial_scale);
  c.depth_min = _mm512_set1_ps(m.depth_min);
  c.depth_max = _mm512_set1_ps(m.depth_max);
  c.unit = _mm512_set1_ps(r.normal->unit);
  const NormalTablesAvx512 normal(*r.normal);
  const uint16_t* axial = r.bits + 2 * w;
  int x = 0;
  for (; x + 32 <= w; x += 32) {  // 32 normal values at once, for two vectors of readings
    const __m512i n = normal(_mm512_loadu_si512(axial + x));
    depthReadingsAvx512(c, r, x, _mm512_castsi512_si256(n));
    depthReadingsAvx512(c, r, x + 16, _mm512_extracti64x4_epi64(n, 1));
  }
  for (; x + 16 <= w; x += 16) {
    const __m512i draws =
        _mm512_castsi256_si512(_mm256_loadu_si256(reinterpret_cast<const __m256i*>(axial + x)));
    depthReadingsAvx512(c, r, x, _mm512_castsi512_si256(normal(draws)));
  }
  addDepthNoisePortable(m, r, x);
}

// The same units and readings, 16 pixels a step; every division is made and the lanes selected.
COW_AVX512_TARGET bool disparityUnitsAvx512(const float* depth, uint16_t* units, size_t n) {
  const __m512 k = _mm512_set1_ps(kDisparityPerMetre), half = _mm512_set1_ps(0.5f);
  const __m512 nearest = _mm512_set1_ps(kNearestUnitDepth);
  const __m512i one = _mm512_set1_epi32(1);
  __mmask16 wrong = 0;
  size_t i = 0;
  for (; i + 16 <= n; i += 16) {
    const __m512 z = _mm512_loadu_ps(depth + i);
    const __mmask16 hit = _mm512_cmp_ps_mask(z, nearest, _CMP_GE_OQ);
    const __m512 x = _mm512_add_ps(_mm512_div_ps(k, _mm512_mask_blend_ps(hit, k, z)), half);
    const __m512i u = _mm512_maskz_cvttps_epi32(hit, x);
    const __m512 back = _mm512_maskz_div_ps(_mm512_test_epi32_mask(u, u), k,
                                            _mm512_cvtepi32_ps(_mm512_max_epi32(u, one)));
    wrong |= _mm512_cmp_ps_mask(back, z, _CMP_NEQ_UQ);
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(units + i), _mm512_cvtepi32_epi16(u));
  }
  return disparityUnitsPortable(depth, units, n, i) && wrong == 0;
}

COW_AVX512_TARGET void readingsOfUnitsAvx512(const uint16_t* units, float* depth, size_t n) {
  const __m512 k = _mm512_set1_ps(kDisparityPerMetre);
  const __m512i one = _mm512_set1_epi32(1);
  size_t i = 0;
  for (; i + 16 <= n; i += 16) {
    const __m512i u =
        _mm512_cvtepu16_epi32(_mm256_loadu_si256(reinterpret_cast<const __m256i*>(units + i)));
    _mm512_storeu_ps(depth + i, _mm512_maskz_div_ps(_mm512_test_epi32_mask(u, u), k,
                                                    _mm512_cvtepi32_ps(_mm512_max_epi32(u, one))));
  }
  readingsOfUnitsPortable(units, depth, n, i);
}

#pragma GCC diagnostic pop

bool hasAvx512() {
  static const bool has = __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512bw");
  return has;
}
#else
bool hasAvx512() { return false; }
#endif

std::atomic<bool> force_portable{false};
bool useAvx512() { return hasAvx512() && !force_portable.load(std::memory_order_relaxed); }

void fillLaneBits(LaneBits& g, uint64_t* out, size_t blocks) {
#if COW_NOISE_AVX512
  if (useAvx512()) return fillLaneBitsAvx512(g, out, blocks);
#endif
  fillLaneBitsPortable(g, out, blocks);
}

void addRgbNoise(const NormalTables& t, const uint16_t* bits, uint8_t* v, size_t count) {
#if COW_NOISE_AVX512
  if (useAvx512()) return addRgbNoiseAvx512(t, bits, v, count);
#endif
  addRgbNoisePortable(t, bits, v, count);
}

void addDepthNoise(const Model& m, const DepthRow& r) {
#if COW_NOISE_AVX512
  if (useAvx512()) return addDepthNoiseAvx512(m, r);
#endif
  addDepthNoisePortable(m, r, 0);
}

void noiseRgb(const Model& m, LaneBits& lanes, uint64_t* bits, uint8_t* rgb, size_t values) {
  for (size_t start = 0; start < values; start += 4 * kRgbWordsPerChunk) {
    const size_t count = std::min(values - start, 4 * kRgbWordsPerChunk);
    fillLaneBits(lanes, bits, (count + 31) / 32);  // 4 values a word, 8 words a block
    addRgbNoise(m.rgb_noise, reinterpret_cast<const uint16_t*>(bits), rgb + start, count);
  }
}

void noiseDepth(const Model& m, LaneBits& lanes, ThreadBuffers& buf, float* depth, int width,
                int height) {
  const int r = m.shift;
  const int ring_rows = 2 * r + 1;
  const auto w = static_cast<size_t>(width);
  float* ring = buf.ring.data();
  const auto ringRow = [&](int y) {
    return static_cast<int32_t>(w * static_cast<size_t>(y % ring_rows));
  };
  // The ring holds the clean rows y - r .. y + r while row y is written (rows above y are
  // noisy already, rows below untouched).
  for (int y = 0; y < std::min(r, height); ++y)
    std::memcpy(ring + ringRow(y), depth + w * static_cast<size_t>(y), w * sizeof(float));
  int32_t offsets[2 * kMaxShift + 1];
  for (int y = 0; y < height; ++y) {
    if (y + r < height)
      std::memcpy(ring + ringRow(y + r), depth + w * static_cast<size_t>(y + r), w * sizeof(float));
    for (int dy = -r; dy <= r; ++dy)
      offsets[dy + r] = ringRow(std::min(std::max(y + dy, 0), height - 1));
    fillLaneBits(lanes, buf.bits.data(), (w + 7) / 8);
    addDepthNoise(m, {&unitNormal(), reinterpret_cast<const uint16_t*>(buf.bits.data()), ring,
                      offsets, width, depth + w * static_cast<size_t>(y)});
  }
}

}  // namespace

void setPortableSensorNoiseKernels(bool portable) { force_portable.store(portable); }
const char* sensorNoiseKernelName() { return useAvx512() ? "avx512" : "portable"; }

double standardNormalQuantile(double p) {
  COW_ASSERT(p > 0 && p < 1);
  // Acklam's coefficients: a central rational function and one for each tail.
  static constexpr double a[] = {-3.969683028665376e+01, 2.209460984245205e+02,
                                 -2.759285104469687e+02, 1.383577518672690e+02,
                                 -3.066479806614716e+01, 2.506628277459239e+00};
  static constexpr double b[] = {-5.447609879822406e+01, 1.615858368580409e+02,
                                 -1.556989798598866e+02, 6.680131188771972e+01,
                                 -1.328068155288572e+01};
  static constexpr double c[] = {-7.784894002430293e-03, -3.223964580411365e-01,
                                 -2.400758277161838e+00, -2.549732539343734e+00,
                                 4.374664141464968e+00,  2.938163982698783e+00};
  static constexpr double d[] = {7.784695709041462e-03, 3.224671290700398e-01,
                                 2.445134137142996e+00, 3.754408661907416e+00};
  constexpr double kLow = 0.02425;
  const auto tail = [&](double q) {
    return (((((c[0] * q + c[1]) * q + c[2]) * q + c[3]) * q + c[4]) * q + c[5]) /
           ((((d[0] * q + d[1]) * q + d[2]) * q + d[3]) * q + 1);
  };
  if (p < kLow) return tail(std::sqrt(-2 * portableLog(p)));
  if (p > 1 - kLow) return -tail(std::sqrt(-2 * portableLog(1 - p)));
  const double q = p - 0.5, r = q * q;
  return (((((a[0] * r + a[1]) * r + a[2]) * r + a[3]) * r + a[4]) * r + a[5]) * q /
         (((((b[0] * r + b[1]) * r + b[2]) * r + b[3]) * r + b[4]) * r + 1);
}

float standardNormalOfDraw(uint16_t u) {
  const NormalTables& t = unitNormal();
  return static_cast<float>(fixedNormal(t, u)) * t.unit;
}

float axialNoiseStd(float z_m) {
  const float e = z_m - 0.4f;
  return 0.0012f + 0.0019f * e * e;
}

float lateralNoisePixels(const Camera& camera) {
  const float focal_px = 0.5f * static_cast<float>(camera.width) / std::tan(0.5f * camera.hfov_rad);
  return kKinectLateralPx * focal_px / kKinectFocalPx;
}

float quantizeDisparity(float z_m) {
  if (!(z_m > 0)) return 0;
  const float units = std::nearbyint(kDisparityPerMetre / z_m);
  return units >= 1 ? kDisparityPerMetre / units : 0.0f;
}

void checkSensorNoiseConfig(const SensorNoiseConfig& config) {
  if (!(config.depth_min_m < config.depth_max_m)) {
    char what[120];
    std::snprintf(what, sizeof what, "depth_min_m (%g) must be below depth_max_m (%g)",
                  config.depth_min_m, config.depth_max_m);
    throw Error("sensor_noise", what);
  }
  if (config.depth && !(config.depth_min_m >= kNearestDepthMinM)) {
    char what[160];
    std::snprintf(what, sizeof what,
                  "depth_min_m (%g) must be at least %g with depth noise: nearer readings have "
                  "more disparity units than 16 bits hold",
                  config.depth_min_m, kNearestDepthMinM);
    throw Error("sensor_noise", what);
  }
}

bool disparityUnitsOfReadings(const float* depth, uint16_t* units, size_t n) {
#if COW_NOISE_AVX512
  if (useAvx512()) return disparityUnitsAvx512(depth, units, n);
#endif
  return disparityUnitsPortable(depth, units, n, 0);
}

void readingsOfDisparityUnits(const uint16_t* units, float* depth, size_t n) {
#if COW_NOISE_AVX512
  if (useAvx512()) return readingsOfUnitsAvx512(units, depth, n);
#endif
  readingsOfUnitsPortable(units, depth, n, 0);
}

void addSensorNoiseColumns(const SensorNoiseConfig& config, Table& table) {
  COW_ASSERT(table.has(kDepth.name));
  if (!table.has(kSensorRng.name)) {
    std::span<Rng> rngs = table.add(kSensorRng);
    // Valid streams until resetSensorNoise seeds each slot for its episode.
    for (size_t s = 0; s < rngs.size(); ++s)
      rngs[s] = Rng(0, static_cast<int64_t>(s), rng_streams::kSensor);
  }
  if (config.keep_clean && !table.has(kCleanDepth.name)) {
    if (table.has(kRgb.name)) table.add(kCleanRgb, table.info(kRgb.name).slot_shape);
    table.add(kCleanDepth, table.info(kDepth.name).slot_shape);
  }
}

void resetSensorNoise(Table& table, int32_t slot, uint64_t run_seed, int64_t episode_id) {
  table.slot(kSensorRng, slot)[0] = Rng(run_seed, episode_id, rng_streams::kSensor);
}

struct SensorNoiseSystem::Impl {
  Model model;
  Camera camera;
  tbb::enumerable_thread_specific<ThreadBuffers> buffers;
};

SensorNoiseSystem::SensorNoiseSystem(const SensorNoiseConfig& config, const Camera& camera)
    : impl_(std::make_unique<Impl>()) {
  checkSensorNoiseConfig(config);
  Model& m = impl_->model;
  m.rgb = config.rgb && config.rgb_intensity > 0;
  m.depth = config.depth;
  m.keep_clean = config.keep_clean;
  m.rgb_noise = normalTables(255.0 * static_cast<double>(config.rgb_intensity));
  m.axial_scale = config.depth_scale;
  m.lateral_px = config.depth_scale * lateralNoisePixels(camera);
  // Four std cover all but 6e-5 of the jitter; the rest is clamped to the ring.
  m.shift = std::min(kMaxShift, static_cast<int>(std::ceil(4.0f * m.lateral_px - 0.5f)));
  // The first draw whose jitter reaches -shift + k + 1 (draws are ordered like their quantiles).
  for (int k = 0; k < 2 * m.shift; ++k) {
    const double edge = -m.shift + k + 0.5;  // round() crosses here
    uint32_t lo = 0, hi = 1u << 16;          // the answer is in [lo, hi]
    while (lo < hi) {
      const uint32_t mid = (lo + hi) / 2;
      const double n = standardNormalQuantile((mid + 0.5) / 65536.0);
      if (static_cast<double>(m.lateral_px) * n >= edge)
        hi = mid;
      else
        lo = mid + 1;
    }
    m.jitter_from[static_cast<size_t>(k)] = lo;
  }
  m.depth_min = config.depth_min_m;
  m.depth_max = config.depth_max_m;
  m.dropout_below =
      static_cast<uint32_t>(std::llround(static_cast<double>(config.depth_dropout) * 65536.0));
  impl_->camera = camera;
  unitNormal();  // built here, not inside the first tick
}

SensorNoiseSystem::~SensorNoiseSystem() = default;

bool SensorNoiseSystem::enabled() const { return impl_->model.rgb || impl_->model.depth; }

void SensorNoiseSystem::run(Table& table, std::span<const int32_t> only) {
  const Model& m = impl_->model;
  if (!m.rgb && !m.depth) return;
  const std::span<const int32_t> active =
      table.has(kActive.name) ? table.get(kActive) : std::span<const int32_t>{};
  const std::span<Rng> rngs = table.get(kSensorRng);
  const bool colour = table.has(kRgb.name);
  const ColourSlots coloured_slots = colourSlots(table);
  const std::span<uint8_t> rgb = colour ? table.get(kRgb) : std::span<uint8_t>{};
  const std::span<float> depth = table.get(kDepth);
  const int width = impl_->camera.width, height = impl_->camera.height;
  const size_t pixels = static_cast<size_t>(width) * static_cast<size_t>(height);
  COW_ASSERT(depth.size() == pixels * static_cast<size_t>(table.capacity()));
  const std::span<uint8_t> clean_rgb =
      m.keep_clean && colour ? table.get(kCleanRgb) : std::span<uint8_t>{};
  const std::span<float> clean_depth = m.keep_clean ? table.get(kCleanDepth) : std::span<float>{};

  tbb::parallel_for(
      tbb::blocked_range<int32_t>(0, table.capacity()),
      traced([&](const tbb::blocked_range<int32_t>& r) {
        ThreadBuffers& buf = impl_->buffers.local();
        const size_t ring = static_cast<size_t>(2 * m.shift + 1) * static_cast<size_t>(width);
        const size_t words = std::max(kRgbWordsPerChunk, (static_cast<size_t>(width) + 7) / 8 * 8);
        if (buf.bits.size() < words) buf.bits.resize(words);
        if (buf.ring.size() < ring) buf.ring.resize(ring);
        for (int32_t s = r.begin(); s != r.end(); ++s) {
          const bool chosen = only.empty() ? active.empty() || active[s] != 0 : only[s] != 0;
          if (!chosen) continue;
          const auto slot = static_cast<size_t>(s);
          // The slots render gave colour: the others' kRgb is not this frame's.
          const bool coloured = coloured_slots(s);
          uint8_t* pixels_rgb = coloured ? rgb.data() + 3 * pixels * slot : nullptr;
          float* range = depth.data() + pixels * slot;
          if (m.keep_clean) {
            if (coloured) std::memcpy(clean_rgb.data() + 3 * pixels * slot, pixels_rgb, 3 * pixels);
            std::memcpy(clean_depth.data() + pixels * slot, range, pixels * sizeof(float));
          }
          // One draw stream per image, each seeded from the slot's stream in this order. Without
          // colour the colour's stream is still seeded, so the depth noise stays the same.
          if (m.rgb) {
            LaneBits lanes(rngs[slot]);
            if (coloured) noiseRgb(m, lanes, buf.bits.data(), pixels_rgb, 3 * pixels);
          }
          if (m.depth) {
            LaneBits lanes(rngs[slot]);
            noiseDepth(m, lanes, buf, range, width, height);
          }
        }
      }));
}

}  // namespace cow
