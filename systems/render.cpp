#include "systems/render.hpp"

#include <embree3/rtcore.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstring>
#include <limits>
#include <map>
#include <mutex>
#include <numeric>
#include <optional>
#include <string>
#include <tuple>
#include <vector>

#include "components/episode.hpp"
#include "components/observation.hpp"
#include "engine/error.hpp"
#include "engine/log.hpp"
#include "engine/trace.hpp"
#include "systems/failure_check.hpp"

#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#include <immintrin.h>
#define COW_RENDER_AVX512 1
#define COW_AVX512_TARGET __attribute__((target("avx512f,avx512dq,avx512bw,avx512vl,fma")))
#else
#define COW_RENDER_AVX512 0
#endif

namespace cow {
namespace {

// A packet is one 4x4 pixel tile; lane i is pixel (i % 4, i / 4) of the tile, so each 128-bit
// quarter of a 16-lane vector is one image row of the tile.
inline constexpr int kTile = 4;
inline constexpr int kLanes = kTile * kTile;
// Packets of a tile row traced in one call: Embree takes a coherent stream of them through the
// BVH in one frustum, which costs less than a call a packet (intersect-only x1.06 at B = 256).
inline constexpr int kPacketsPerTrace = 4;
inline constexpr int kMaxTextureSide = 1024;
inline constexpr int32_t kMaxInstance = (1 << 24) - 1;

// Lighting, as factors on albedo: a sun from above (and a little behind-right of a view along
// -Z; kSun* points towards it), a weaker headlight so that faces edge-on to the sun still read,
// and ambient. Their sum stays near 1 for a face lit by both.
inline constexpr float kAmbient = 0.25f;
inline constexpr float kSun = 0.55f;
inline constexpr float kHeadlight = 0.35f;
inline constexpr float kSunX = 0.3292f, kSunY = 0.8778f, kSunZ = 0.3475f;  // unit length

// Shading record of one BVH triangle, indexed by Embree's primID; 32 bytes, so a hit gathers
// from one cache line. Texture coordinates are in texel units of the triangle's texture with y
// flipped (row 0 = top = v 1) and the half-texel offset of bilinear filtering folded in, so the
// sample point is (x0 + dx1 * u + dx2 * v, y0 + dy1 * u + dy2 * v) for barycentrics (u, v).
struct alignas(32) TriangleShade {
  float x0, y0;
  float dx1, dy1;
  float dx2, dy2;
  uint32_t texel_offset;    // first texel of the texture in RenderScene::Impl::texels
  uint32_t instance_shape;  // Instance::id | log2 width << 24 | log2 height << 28
};
static_assert(sizeof(TriangleShade) == 32);

// A texture in the texel pool: RGBA8 (A unused), power-of-two sides so that wrapping is a mask,
// each row followed by a copy of its first texel (row stride width + 1), so that the two
// texels side by side of a bilinear lookup are one unaligned 64-bit load; its mipmap levels
// follow, laid out alike (mipOffset).
struct PooledTexture {
  uint32_t offset = 0;
  uint32_t width_shift = 0, height_shift = 0;
};

void onEmbreeError(void*, RTCError code, const char* message) {
  if (code == RTC_ERROR_NONE) return;
  logWarning(std::string("embree: error ") + std::to_string(static_cast<int>(code)) + ": " +
             (message != nullptr ? message : ""));
}

// One Embree device for the process: every RenderScene's BVH lives on it, and its error
// callback is registered once, when it is made.
std::shared_ptr<RTCDeviceTy> sharedDevice() {
  static std::mutex mutex;
  static std::weak_ptr<RTCDeviceTy> weak;
  std::lock_guard lock(mutex);
  if (auto device = weak.lock()) return device;
  RTCDevice raw = rtcNewDevice(nullptr);
  if (raw == nullptr) {
    throw Error("embree", "cannot create a device (error " +
                              std::to_string(static_cast<int>(rtcGetDeviceError(nullptr))) + ")");
  }
  rtcSetDeviceErrorFunction(raw, onEmbreeError, nullptr);
  std::shared_ptr<RTCDeviceTy> device(raw, rtcReleaseDevice);
  weak = device;
  return device;
}

uint32_t ceilLog2(int n) {
  uint32_t s = 0;
  while ((1 << s) < n && (1 << s) < kMaxTextureSide) ++s;
  return s;
}

// A texture resampled to power-of-two sides (bilinear, wrapping, texel centres aligned), as
// RGB floats 0..255; one that already has such sides is copied exactly. Then its mipmap: each
// level halves both sides, down to a side of one texel.
struct ResampledTexture {
  uint32_t width_shift = 0, height_shift = 0;
  std::vector<float> rgb;                  // [Size: height * width * 3]
  std::vector<std::vector<float>> levels;  // [Size: min(shifts)][Size: (h >> l) * (w >> l) * 3]
};

// The levels of a texture's mipmap below level 0, how many there are: until its shorter side is
// one texel.
uint32_t mipLevels(uint32_t width_shift, uint32_t height_shift) {
  return std::min(width_shift, height_shift);
}

// Where level `level` of a pooled texture starts, from its level 0: the levels are back to back,
// each (w + 1) * h texels (rows with their wrap copy). In closed form, as the kernels compute it:
// the sum over k < level of (w h / 4^k + h / 2^k).
uint32_t mipOffset(uint32_t width_shift, uint32_t height_shift, uint32_t level) {
  const uint32_t area4 = 4u << (width_shift + height_shift), height2 = 2u << height_shift;
  return (area4 - (area4 >> (2 * level))) / 3 + (height2 - (height2 >> level));
}

// Level l + 1 from level l (w x h, both even or the level is not made): each texel is the mean
// of its four, in linear light (texels are gamma-2 encoded), so that a distant texture keeps its
// brightness.
std::vector<float> halve(const std::vector<float>& rgb, size_t w, size_t h) {
  std::vector<float> out((w / 2) * (h / 2) * 3);
  for (size_t y = 0; y < h / 2; ++y)
    for (size_t x = 0; x < w / 2; ++x)
      for (size_t c = 0; c < 3; ++c) {
        const auto at = [&](size_t yy, size_t xx) {
          const float v = rgb[(yy * w + xx) * 3 + c];
          return v * v;
        };
        const float sum = at(2 * y, 2 * x) + at(2 * y, 2 * x + 1) + at(2 * y + 1, 2 * x) +
                          at(2 * y + 1, 2 * x + 1);
        out[(y * (w / 2) + x) * 3 + c] = std::sqrt(0.25f * sum);
      }
  return out;
}

void addMipLevels(ResampledTexture& t) {
  const uint32_t n = mipLevels(t.width_shift, t.height_shift);
  for (uint32_t l = 0; l < n; ++l) {
    const std::vector<float>& above = l == 0 ? t.rgb : t.levels.back();
    t.levels.push_back(
        halve(above, size_t{1} << (t.width_shift - l), size_t{1} << (t.height_shift - l)));
  }
}

ResampledTexture resample(const Texture& tex) {
  ResampledTexture out;
  out.width_shift = ceilLog2(tex.width);
  out.height_shift = ceilLog2(tex.height);
  const int w = 1 << out.width_shift, h = 1 << out.height_shift;
  out.rgb.resize(static_cast<size_t>(w) * h * 3);
  if (w == tex.width && h == tex.height) {
    std::copy(tex.rgb.begin(), tex.rgb.end(), out.rgb.begin());
    return out;
  }
  // The two source texels (wrapped) and the weight of the second, per output column and row:
  // computed once, not per channel and texel (a house's textures load 5x faster so).
  struct Taps {
    std::vector<int32_t> first, second;
    std::vector<float> weight;
  };
  const auto taps = [](int out_size, int in_size) {
    Taps t;
    const float scale = static_cast<float>(in_size) / out_size;
    const auto wrap = [in_size](int i) { return ((i % in_size) + in_size) % in_size; };
    for (int i = 0; i < out_size; ++i) {
      const float f = (i + 0.5f) * scale - 0.5f;
      const int i0 = static_cast<int>(std::floor(f));
      t.first.push_back(wrap(i0));
      t.second.push_back(wrap(i0 + 1));
      t.weight.push_back(f - i0);
    }
    return t;
  };
  const Taps columns = taps(w, tex.width), rows = taps(h, tex.height);
  const size_t stride = static_cast<size_t>(tex.width) * 3;
  for (int y = 0; y < h; ++y) {
    const uint8_t* r0 = tex.rgb.data() + static_cast<size_t>(rows.first[y]) * stride;
    const uint8_t* r1 = tex.rgb.data() + static_cast<size_t>(rows.second[y]) * stride;
    const float ay = rows.weight[y];
    float* o = &out.rgb[static_cast<size_t>(y) * w * 3];
    for (int x = 0; x < w; ++x, o += 3) {
      const size_t c0 = static_cast<size_t>(columns.first[x]) * 3;
      const size_t c1 = static_cast<size_t>(columns.second[x]) * 3;
      const float ax = columns.weight[x];
      for (int c = 0; c < 3; ++c) {
        const float p00 = r0[c0 + c], p01 = r0[c1 + c], p10 = r1[c0 + c], p11 = r1[c1 + c];
        o[c] = (1 - ay) * ((1 - ax) * p00 + ax * p01) + ay * ((1 - ax) * p10 + ax * p11);
      }
    }
  }
  return out;
}

float finiteOr0(float x) { return std::isfinite(x) ? x : 0.0f; }

// sqrt(Kd) in 1/255 steps: texels are treated as gamma-2 encoded, so multiplying an encoded
// texel by sqrt(Kd) multiplies its linear value by Kd.
uint32_t encodedKd(float kd) {
  return static_cast<uint32_t>(std::sqrt(std::clamp(finiteOr0(kd), 0.0f, 1.0f)) * 255.0f + 0.5f);
}

}  // namespace

struct RenderScene::Impl {
  std::string name;
  std::shared_ptr<RTCDeviceTy> device;
  RTCScene bvh = nullptr;
  int64_t triangles = 0;
  // [Size: triangles + 1]; the last record is what a miss shades: instance 0, a black texel.
  std::vector<TriangleShade> shades;
  // Every (texture, Kd) pair's texels with Kd multiplied in, back to back, as PooledTexture
  // describes; an untextured material is a 1x1 texture of its Kd. Texture 0 is black (misses).
  std::vector<uint32_t> texels;

  ~Impl() {
    if (bvh != nullptr) rtcReleaseScene(bvh);
  }
};

RenderScene::RenderScene(const Scene& scene, BvhQuality quality, int32_t trace_track)
    : impl_(std::make_unique<Impl>()) {
  Impl& s = *impl_;
  s.name = scene.name;
  const std::string where = scene.name.empty() ? std::string("scene") : scene.name;
  const SceneMesh& mesh = scene.mesh;
  const size_t n_vertices = mesh.positions.size();
  const size_t n_triangles = mesh.triangles.size();
  if (mesh.triangle_material.size() != n_triangles || mesh.triangle_instance.size() != n_triangles)
    throw Error(where, "per-triangle material and instance lists do not match the triangle count");
  if (!mesh.uvs.empty() && mesh.uvs.size() != n_vertices)
    throw Error(where, "has " + std::to_string(mesh.uvs.size()) + " texture coordinates for " +
                           std::to_string(n_vertices) + " vertices");
  if (n_vertices > std::numeric_limits<uint32_t>::max())
    throw Error(where, "too many vertices for the renderer");

  // The phases of a house load on cow profile's trace.
  std::optional<TraceScope> phase(std::in_place, "textures", trace_track);
  for (const Texture& tex : scene.textures) {
    const std::string tex_name = tex.name.empty() ? where : tex.name;
    if (tex.width <= 0 || tex.height <= 0)
      throw Error(tex_name, "texture has no pixels (" + std::to_string(tex.width) + "x" +
                                std::to_string(tex.height) + ")");
    if (tex.rgb.size() != static_cast<size_t>(tex.width) * tex.height * 3)
      throw Error(tex_name, "texture pixel data does not match its size " +
                                std::to_string(tex.width) + "x" + std::to_string(tex.height));
  }
  // Each texture on its own task: the result does not depend on which thread made it.
  std::vector<ResampledTexture> textures(scene.textures.size());
  tbb::parallel_for(size_t{0}, textures.size(), [&](size_t i) {
    textures[i] = resample(scene.textures[i]);
    addMipLevels(textures[i]);
  });

  phase.emplace("texel pool", trace_track);
  // Each material's texels, with Kd multiplied in; materials that share both share texels. The
  // layout first, in material order, then every entry's texels written in parallel.
  struct PoolEntry {
    PooledTexture pooled;
    int32_t texture;
    uint32_t kr, kg, kb;
  };
  std::vector<PoolEntry> entries;
  size_t pool_size = 2;  // the miss texture: 1x1 black, and its wrap copy
  std::map<std::tuple<int32_t, uint32_t, uint32_t, uint32_t>, PooledTexture> pooled;
  std::vector<PooledTexture> material_texels;
  material_texels.reserve(scene.materials.size());
  for (const Material& m : scene.materials) {
    if (m.texture < -1 || m.texture >= static_cast<int32_t>(textures.size()))
      throw Error(where, "material '" + m.name + "' refers to texture " +
                             std::to_string(m.texture) + " of " + std::to_string(textures.size()));
    const uint32_t kr = encodedKd(m.diffuse.x), kg = encodedKd(m.diffuse.y),
                   kb = encodedKd(m.diffuse.z);
    const auto key = std::make_tuple(m.texture, kr, kg, kb);
    auto found = pooled.find(key);
    if (found == pooled.end()) {
      PooledTexture p;
      p.offset = static_cast<uint32_t>(pool_size);
      if (m.texture < 0) {
        pool_size += 2;
      } else {
        const ResampledTexture& t = textures[m.texture];
        p.width_shift = t.width_shift;
        p.height_shift = t.height_shift;
        const uint32_t levels = mipLevels(t.width_shift, t.height_shift);
        pool_size += mipOffset(t.width_shift, t.height_shift, levels) +
                     (((size_t{1} << (t.width_shift - levels)) + 1) << (t.height_shift - levels));
      }
      // The kernels index texels with signed 32-bit gathers.
      if (pool_size > static_cast<size_t>(std::numeric_limits<int32_t>::max()))
        throw Error(where, "too many texture texels for the renderer");
      entries.push_back({p, m.texture, kr, kg, kb});
      found = pooled.emplace(key, p).first;
    }
    material_texels.push_back(found->second);
  }
  s.texels.assign(pool_size, 0);
  tbb::parallel_for(size_t{0}, entries.size(), [&](size_t e) {
    const PoolEntry& entry = entries[e];
    const auto q = [](float c, uint32_t k) {
      return static_cast<uint32_t>(std::clamp(c, 0.0f, 255.0f) * k / 255.0f + 0.5f);
    };
    const auto pack = [&](float r, float g, float b) {
      return q(r, entry.kr) | (q(g, entry.kg) << 8) | (q(b, entry.kb) << 16);
    };
    uint32_t* out = s.texels.data() + entry.pooled.offset;
    if (entry.texture < 0) {
      out[0] = out[1] = pack(255, 255, 255);
      return;
    }
    const ResampledTexture& t = textures[static_cast<size_t>(entry.texture)];
    for (uint32_t l = 0; l <= t.levels.size(); ++l) {
      const std::vector<float>& rgb = l == 0 ? t.rgb : t.levels[l - 1];
      const size_t w = size_t{1} << (t.width_shift - l);
      uint32_t* level = out + mipOffset(t.width_shift, t.height_shift, l);
      for (size_t row = 0; row < rgb.size(); row += 3 * w) {
        for (size_t i = row; i < row + 3 * w; i += 3)
          *level++ = pack(rgb[i], rgb[i + 1], rgb[i + 2]);
        *level++ = pack(rgb[row], rgb[row + 1], rgb[row + 2]);
      }
    }
  });
  const int32_t n_materials = static_cast<int32_t>(scene.materials.size());

  // Keep the opaque triangles; their order is Embree's primID order.
  std::vector<uint32_t> kept;
  kept.reserve(n_triangles);
  for (size_t t = 0; t < n_triangles; ++t) {
    const int32_t m = mesh.triangle_material[t];
    if (m < 0 || m >= n_materials)
      throw Error(where, "triangle " + std::to_string(t) + " refers to material " +
                             std::to_string(m) + " of " + std::to_string(n_materials));
    for (uint32_t v : mesh.triangles[t])
      if (v >= n_vertices)
        throw Error(where, "triangle " + std::to_string(t) + " refers to vertex " +
                               std::to_string(v) + " of " + std::to_string(n_vertices));
    const int32_t instance = mesh.triangle_instance[t];
    if (instance < 0 || instance > kMaxInstanceId)
      throw Error(where, "triangle " + std::to_string(t) + " has instance id " +
                             std::to_string(instance) + ", outside 0.." +
                             std::to_string(kMaxInstanceId) + " (the images' 16 bits)");
    if (!(scene.materials[m].opacity >= 0.5f)) continue;
    kept.push_back(static_cast<uint32_t>(t));
  }
  // The kernels gather records at primID * 8 words with signed 32-bit indices.
  if (kept.size() >= (size_t{1} << 28)) throw Error(where, "too many triangles for the renderer");
  s.triangles = static_cast<int64_t>(kept.size());

  phase.emplace("shading records", trace_track);
  s.shades.resize(kept.size() + 1);
  for (size_t k = 0; k < kept.size(); ++k) {
    const size_t t = kept[k];
    const PooledTexture& tex = material_texels[mesh.triangle_material[t]];
    const float w = static_cast<float>(1u << tex.width_shift);
    const float h = static_cast<float>(1u << tex.height_shift);
    float x[3], y[3];
    for (int c = 0; c < 3; ++c) {
      const Vec2f uv = mesh.uvs.empty() ? Vec2f{} : mesh.uvs[mesh.triangles[t][c]];
      x[c] = finiteOr0(uv.x) * w - 0.5f;
      y[c] = (1.0f - finiteOr0(uv.y)) * h - 0.5f;
    }
    const uint32_t packed = static_cast<uint32_t>(mesh.triangle_instance[t]) |
                            (tex.width_shift << 24) | (tex.height_shift << 28);
    s.shades[k] = TriangleShade{x[0],        y[0],        x[1] - x[0], y[1] - y[0],
                                x[2] - x[0], y[2] - y[0], tex.offset,  packed};
  }
  s.shades.back() = TriangleShade{0, 0, 0, 0, 0, 0, 0, 0};

  // new device-side geometry -> fill its buffers -> commit -> attach to the scene -> release our
  // handle (the scene keeps it alive).
  phase.emplace("BVH", trace_track);
  s.device = sharedDevice();
  RTCDevice device = s.device.get();
  s.bvh = rtcNewScene(device);
  rtcSetSceneFlags(s.bvh, RTC_SCENE_FLAG_NONE);  // static: built once, traced many times
  const RTCBuildQuality build_quality = quality == BvhQuality::kHigh     ? RTC_BUILD_QUALITY_HIGH
                                        : quality == BvhQuality::kMedium ? RTC_BUILD_QUALITY_MEDIUM
                                                                         : RTC_BUILD_QUALITY_LOW;
  rtcSetSceneBuildQuality(s.bvh, build_quality);
  if (!kept.empty()) {
    RTCGeometry geom = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_TRIANGLE);
    rtcSetGeometryBuildQuality(geom, build_quality);
    // Embree may read 16 bytes at the last vertex, so vertices are padded to 4 floats.
    auto* vertices = static_cast<float*>(rtcSetNewGeometryBuffer(
        geom, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 4 * sizeof(float), n_vertices));
    auto* indices = static_cast<uint32_t*>(rtcSetNewGeometryBuffer(
        geom, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 3 * sizeof(uint32_t), kept.size()));
    if (vertices == nullptr || indices == nullptr) {
      rtcReleaseGeometry(geom);
      throw Error(where, "embree could not allocate the geometry buffers");
    }
    for (size_t v = 0; v < n_vertices; ++v) {
      vertices[4 * v + 0] = mesh.positions[v].x;
      vertices[4 * v + 1] = mesh.positions[v].y;
      vertices[4 * v + 2] = mesh.positions[v].z;
      vertices[4 * v + 3] = 0.0f;
    }
    for (size_t k = 0; k < kept.size(); ++k)
      std::memcpy(indices + 3 * k, mesh.triangles[kept[k]].data(), 3 * sizeof(uint32_t));
    rtcCommitGeometry(geom);
    rtcAttachGeometryByID(s.bvh, geom, 0);
    rtcReleaseGeometry(geom);
  }
  rtcCommitScene(s.bvh);
  const RTCError error = rtcGetDeviceError(device);
  if (error != RTC_ERROR_NONE)
    throw Error(where, "embree failed to build the BVH (error " +
                           std::to_string(static_cast<int>(error)) + ")");
}

RenderScene::~RenderScene() = default;
RenderScene::RenderScene(RenderScene&&) noexcept = default;
RenderScene& RenderScene::operator=(RenderScene&&) noexcept = default;
const std::string& RenderScene::name() const { return impl_->name; }
int64_t RenderScene::triangleCount() const { return impl_->triangles; }

namespace {

// Per-call camera constants: the ray through pixel (px, py) is
// forward + right * ((px + 0.5) * step_x - half_x) + up * (half_y - (py + 0.5) * step_y),
// whose component along forward is 1, so Embree's hit distance is the z-depth.
struct RayGrid : ImagePlane {
  int32_t width, height;
  int32_t tiles_x, tiles_y;
  float camera_height;
};

RayGrid rayGrid(const Camera& camera) {
  RayGrid g{};
  g.width = camera.width;
  g.height = camera.height;
  g.tiles_x = (camera.width + kTile - 1) / kTile;
  g.tiles_y = (camera.height + kTile - 1) / kTile;
  static_cast<ImagePlane&>(g) = imagePlaneOf(camera);
  g.camera_height = camera.camera_height;
  return g;
}

// Where one slot's images go.
struct SlotImages {
  uint8_t* rgb;  // nullptr: depth and instance only
  float* depth;
  InstanceId* instance;
  // The slot's kDepthChange, when failure_check judges its frame this tick: each tile row's
  // block of it gets the new depth against the frame it replaces.
  DepthChange* depth_change = nullptr;
};

// A tile row's images, drawn into a buffer of the thread (in the cache) and then copied out
// whole: the frame it replaces can be measured against it, and a kernel can stream it out.
struct RowBlock {
  std::vector<float> depth;
  std::vector<InstanceId> instance;
  std::vector<uint8_t> rgb;

  SlotImages images() { return {rgb.data(), depth.data(), instance.data()}; }
};

RowBlock& rowBlock(int32_t width) {
  thread_local RowBlock block;
  const size_t pixels = static_cast<size_t>(kTile) * width;
  if (block.depth.size() < pixels) {
    block.depth.resize(pixels);
    block.instance.resize(pixels);
    block.rgb.resize(3 * pixels);
  }
  return block;
}

// Tile row `ty` (`rows` image rows, whole) of the block into the slot's images, by `copy`
// (to, from, bytes); first the depth change against the frame there, when asked.
static_assert(kTile == kDepthChangeRows, "render measures the depth change a tile row a block");
template <bool kColour, typename Copy>
void copyRowOut(const RayGrid& g, int ty, int rows, const RowBlock& block, const SlotImages& img,
                Copy&& copy) {
  const size_t first = static_cast<size_t>(ty) * kTile * g.width;
  const size_t pixels = static_cast<size_t>(rows) * g.width;
  if (img.depth_change != nullptr) {
    img.depth_change[ty] = depthChange(block.depth.data(), img.depth + first, pixels);
  }
  copy(img.depth + first, block.depth.data(), pixels * sizeof(float));
  copy(img.instance + first, block.instance.data(), pixels * sizeof(InstanceId));
  if constexpr (kColour) copy(img.rgb + 3 * first, block.rgb.data(), 3 * pixels);
}

struct View {
  float ex, ey, ez;  // eye
  float fx, fz;      // forward (horizontal)
  float rx, rz;      // right (horizontal)
};

View viewOf(const Pose& pose, float camera_height) {
  const float s = std::sin(pose.yaw), c = std::cos(pose.yaw);
  // forwardOf(yaw) = (-sin, 0, -cos); right = forward x up = (cos, 0, -sin).
  return View{pose.position.x, pose.position.y + camera_height, pose.position.z, -s, -c, c, -s};
}

// The ray fields that stay the same across a row of tiles (Embree writes only tfar and hit).
void initRowRays(const RayGrid& g, const View& v, int ty, RTCRayHit16& rh) {
  for (int i = 0; i < kLanes; ++i) {
    const int py = ty * kTile + i / kTile;
    rh.ray.org_x[i] = v.ex;
    rh.ray.org_y[i] = v.ey;
    rh.ray.org_z[i] = v.ez;
    rh.ray.dir_y[i] = g.half_y - (static_cast<float>(py) + 0.5f) * g.step_y;
    rh.ray.tnear[i] = 0.0f;
    rh.ray.time[i] = 0.0f;
    rh.ray.mask[i] = 0xffffffffu;
    rh.ray.id[i] = static_cast<unsigned>(i);
    rh.ray.flags[i] = 0;
  }
}

// A lane outside the image ends before it starts (tfar < tnear): a stream has no valid mask.
inline constexpr float kOutsideTfar = -1.0f;

// The per-tile fields.
[[gnu::always_inline]] inline void tileRays(const RayGrid& g, const View& v, int tx, int ty,
                                            RTCRayHit16& rh) {
  for (int i = 0; i < kLanes; ++i) {
    const int px = tx * kTile + (i & (kTile - 1));
    const int py = ty * kTile + i / kTile;
    const float cx = (static_cast<float>(px) + 0.5f) * g.step_x - g.half_x;
    const bool inside = px < g.width && py < g.height;
    rh.ray.dir_x[i] = v.fx + v.rx * cx;
    rh.ray.dir_z[i] = v.fz + v.rz * cx;
    rh.ray.tfar[i] = inside ? std::numeric_limits<float>::infinity() : kOutsideTfar;
    rh.hit.geomID[i] = RTC_INVALID_GEOMETRY_ID;
    rh.hit.primID[i] = RTC_INVALID_GEOMETRY_ID;
    rh.hit.u[i] = 0.0f;
    rh.hit.v[i] = 0.0f;
    rh.hit.Ng_x[i] = 0.0f;
    rh.hit.Ng_y[i] = 0.0f;
    rh.hit.Ng_z[i] = 0.0f;
  }
}

// Shaded lanes of one packet, ready to be stored.
struct alignas(64) TileOut {
  float depth[kLanes];
  int32_t instance[kLanes];
  uint32_t rgb[kLanes];  // r | g << 8 | b << 16
};

// The light factor at a hit with geometric normal n (any length) for a ray along d: the normal
// is turned to face the camera; the headlight term is |cos| between normal and ray.
inline float lightFactor(float nx, float ny, float nz, float dx, float dy, float dz) {
  const float nn = nx * nx + ny * ny + nz * nz + 1e-30f;
  const float dd = dx * dx + dy * dy + dz * dz;
  const float nd = nx * dx + ny * dy + nz * dz;
  const float inv_n = 1.0f / std::sqrt(nn);
  float sun = (nx * kSunX + ny * kSunY + nz * kSunZ) * inv_n;
  if (nd > 0) sun = -sun;
  sun = std::max(sun, 0.0f);
  const float head = std::fabs(nd) * inv_n / std::sqrt(dd);
  return kAmbient + kSun * sun + kHeadlight * head;
}

// The mipmap level a hit samples: the one whose texels come nearest to the pixel's footprint.
// A pixel of area `pixel_area` on the image plane at unit distance covers z^2 A |n| / |n.d| of
// a surface with normal n hit at z-depth z along d, and the triangle has texel_area / |n|
// texels per unit of area (texel_area: |dx1 dy2 - dx2 dy1|, Embree's Ng: e1 x e2), so the
// footprint is f2 = z^2 A texel_area / |n.d| texels. Level l (texels 2^l wide) is the one for
// f2 in [4^l / 2, 4^l * 2): floor((floor(log2 f2) + 1) / 2), within 0..max_level. The AVX-512
// path computes the same, with its min and max semantics (NaN, from a miss, takes the top).
inline uint32_t mipLevel(float depth, float pixel_area, float texel_area, float nd,
                         uint32_t max_level) {
  float f2 = depth * depth * pixel_area * texel_area / std::fabs(nd);
  f2 = f2 < 0x1p60f ? f2 : 0x1p60f;
  f2 = f2 > 0x1p-60f ? f2 : 0x1p-60f;
  const int level = (std::ilogb(f2) + 1) >> 1;
  return static_cast<uint32_t>(std::clamp(level, 0, static_cast<int>(max_level)));
}

// Texel coordinate x (of level 0, half-texel offset included) at a level: level 0 keeps x
// exactly, so that pixels that sample it are what they were without a mipmap.
inline float atLevel(float x, uint32_t level) {
  return level == 0 ? x : (x + 0.5f) * std::ldexp(1.0f, -static_cast<int>(level)) - 0.5f;
}

// Portable shading, lane by lane; the AVX-512 path below computes the same. Without colour
// only depth and instance.
template <bool kColour>
void shadeTileScalar(const RenderScene::Impl& s, float pixel_area, const RTCRayHit16& rh,
                     TileOut& out) {
  const uint32_t miss = static_cast<uint32_t>(s.triangles);
  for (int i = 0; i < kLanes; ++i) {
    const bool hit = rh.hit.geomID[i] != RTC_INVALID_GEOMETRY_ID;
    const TriangleShade& t = s.shades[hit ? rh.hit.primID[i] : miss];
    out.depth[i] = hit ? rh.ray.tfar[i] : 0.0f;
    out.instance[i] = static_cast<int32_t>(t.instance_shape & 0xffffffu);
    if constexpr (!kColour) continue;
    const uint32_t shift_x = (t.instance_shape >> 24) & 15u, shift_y = t.instance_shape >> 28;
    const float nd = rh.hit.Ng_x[i] * rh.ray.dir_x[i] + rh.hit.Ng_y[i] * rh.ray.dir_y[i] +
                     rh.hit.Ng_z[i] * rh.ray.dir_z[i];
    const uint32_t level =
        mipLevel(out.depth[i], pixel_area, std::fabs(t.dx1 * t.dy2 - t.dx2 * t.dy1), nd,
                 mipLevels(shift_x, shift_y));
    const uint32_t width_shift = shift_x - level, height_shift = shift_y - level;
    const uint32_t width_mask = (1u << width_shift) - 1, height_mask = (1u << height_shift) - 1;
    const float u = rh.hit.u[i], v = rh.hit.v[i];
    const float x = atLevel(std::clamp(t.x0 + t.dx1 * u + t.dx2 * v, -1.0e7f, 1.0e7f), level);
    const float y = atLevel(std::clamp(t.y0 + t.dy1 * u + t.dy2 * v, -1.0e7f, 1.0e7f), level);
    const float xf = std::floor(x), yf = std::floor(y);
    const float ax = x - xf, ay = y - yf;
    const uint32_t ix = static_cast<uint32_t>(static_cast<int32_t>(xf));
    const uint32_t iy = static_cast<uint32_t>(static_cast<int32_t>(yf));
    const uint32_t y0 = iy & height_mask, y1 = (iy + 1) & height_mask;
    const uint32_t* texture = s.texels.data() + t.texel_offset + mipOffset(shift_x, shift_y, level);
    const uint32_t* row0 = texture + (y0 << width_shift) + y0;
    const uint32_t* row1 = texture + (y1 << width_shift) + y1;
    const uint32_t x0 = ix & width_mask;
    const uint32_t t00 = row0[x0], t01 = row0[x0 + 1];
    const uint32_t t10 = row1[x0], t11 = row1[x0 + 1];
    // Gamma-2 encoded albedo times sqrt(light) is the gamma-2 encoding of albedo * light.
    const float scale = std::sqrt(lightFactor(rh.hit.Ng_x[i], rh.hit.Ng_y[i], rh.hit.Ng_z[i],
                                              rh.ray.dir_x[i], rh.ray.dir_y[i], rh.ray.dir_z[i]));
    uint32_t rgb = 0;
    for (int shift = 0; shift < 24; shift += 8) {
      auto c = [shift](uint32_t texel) { return static_cast<float>((texel >> shift) & 0xffu); };
      const float top = c(t00) + ax * (c(t01) - c(t00));
      const float bottom = c(t10) + ax * (c(t11) - c(t10));
      const float value = std::min((top + ay * (bottom - top)) * scale + 0.5f, 255.0f);
      rgb |= static_cast<uint32_t>(value) << shift;
    }
    out.rgb[i] = rgb;
  }
}

// Stores a packet into a tile row's images (`rows` of them inside the image), as avx512Store.
template <bool kColour>
void storeTileScalar(const RayGrid& g, int tx, int rows, const TileOut& out,
                     const SlotImages& img) {
  const int x_begin = tx * kTile;
  const int n_x = std::min(kTile, g.width - x_begin);
  for (int r = 0; r < rows; ++r) {
    const size_t row = static_cast<size_t>(r) * g.width + x_begin;
    for (int c = 0; c < n_x; ++c) {
      img.depth[row + c] = out.depth[r * kTile + c];
      img.instance[row + c] = static_cast<InstanceId>(out.instance[r * kTile + c]);
      if constexpr (!kColour) continue;
      const uint32_t p = out.rgb[r * kTile + c];
      img.rgb[(row + c) * 3 + 0] = static_cast<uint8_t>(p);
      img.rgb[(row + c) * 3 + 1] = static_cast<uint8_t>(p >> 8);
      img.rgb[(row + c) * 3 + 2] = static_cast<uint8_t>(p >> 16);
    }
  }
}

RTCIntersectContext coherentContext() {
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  context.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
  return context;
}

// The packets of one trace: the rays and, after it, their hits.
struct alignas(64) TracePackets {
  RTCRayHit16 rh[kPacketsPerTrace];
};

// Packets of tile row `ty` whose per-tile fields are still to be set.
TracePackets tracePackets(const RayGrid& g, const View& v, int ty) {
  TracePackets p;
  for (RTCRayHit16& rh : p.rh) initRowRays(g, v, ty, rh);
  return p;
}

// Traces the first `count` packets together (the same call in both kernels, so that their hits
// agree bit for bit).
void traceTogether(const RenderScene::Impl& s, RTCIntersectContext& context, TracePackets& p,
                   int count) {
  rtcIntersectNM(s.bvh, &context, reinterpret_cast<RTCRayHitN*>(p.rh), kLanes,
                 static_cast<unsigned>(count), sizeof(RTCRayHit16));
}

// The packets of the trace of tiles `first`.. of a row: four, fewer at its end, none past it.
int packetsFrom(const RayGrid& g, int first) {
  return std::clamp(g.tiles_x - first, 0, kPacketsPerTrace);
}

// Sets the per-tile fields of the trace of tiles `first`.. (tileRays), traces it and returns its
// packets.
int traceTiles(const RenderScene::Impl& s, RTCIntersectContext& context, const RayGrid& g,
               const View& v, int ty, int first, TracePackets& p) {
  const int count = packetsFrom(g, first);
  for (int k = 0; k < count; ++k) tileRays(g, v, first + k, ty, p.rh[k]);
  traceTogether(s, context, p, count);
  return count;
}

template <bool kColour>
void renderTileRowScalar(const RenderScene::Impl& s, const RayGrid& g, const View& v, int ty,
                         const SlotImages& img) {
  RTCIntersectContext context = coherentContext();
  TracePackets p = tracePackets(g, v, ty);
  TileOut out;
  RowBlock& block = rowBlock(g.width);
  const int rows = std::min(kTile, g.height - ty * kTile);
  for (int first = 0; first < g.tiles_x; first += kPacketsPerTrace) {
    const int count = traceTiles(s, context, g, v, ty, first, p);
    for (int k = 0; k < count; ++k) {
      shadeTileScalar<kColour>(s, g.step_x * g.step_y, p.rh[k], out);
      storeTileScalar<kColour>(g, first + k, rows, out, block.images());
    }
  }
  copyRowOut<kColour>(g, ty, rows, block, img, [](void* to, const void* from, size_t bytes) {
    std::memcpy(to, from, bytes);
  });
}

int64_t intersectTileRowScalar(const RenderScene::Impl& s, const RayGrid& g, const View& v,
                               int ty) {
  RTCIntersectContext context = coherentContext();
  TracePackets p = tracePackets(g, v, ty);
  int64_t hits = 0;
  for (int first = 0; first < g.tiles_x; first += kPacketsPerTrace) {
    const int count = traceTiles(s, context, g, v, ty, first, p);
    for (int k = 0; k < count; ++k)
      for (int i = 0; i < kLanes; ++i) hits += p.rh[k].hit.geomID[i] != RTC_INVALID_GEOMETRY_ID;
  }
  return hits;
}

#if COW_RENDER_AVX512
// GCC 12 warns about the _mm512_undefined_* inside its own gather and shift intrinsics.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"

// The AVX-512 path: one 16-lane vector per packet field, gathers for the per-triangle records
// and texels, masked stores for the tile's rows. Same formulas as the scalar path.
struct Avx512Rays {
  __m512 lane_x;  // pixel-centre x offset of each lane inside its tile
  __m512 step_x, half_x, fx, fz, rx, rz;
  __mmask16 row_valid;  // lanes whose row is inside the image
};

COW_AVX512_TARGET inline Avx512Rays avx512Rays(const RayGrid& g, const View& v, int ty) {
  Avx512Rays r;
  r.lane_x = _mm512_setr_ps(0.5f, 1.5f, 2.5f, 3.5f, 0.5f, 1.5f, 2.5f, 3.5f, 0.5f, 1.5f, 2.5f, 3.5f,
                            0.5f, 1.5f, 2.5f, 3.5f);
  r.step_x = _mm512_set1_ps(g.step_x);
  r.half_x = _mm512_set1_ps(g.half_x);
  r.fx = _mm512_set1_ps(v.fx);
  r.fz = _mm512_set1_ps(v.fz);
  r.rx = _mm512_set1_ps(v.rx);
  r.rz = _mm512_set1_ps(v.rz);
  const int rows_inside = std::min(kTile, g.height - ty * kTile);
  r.row_valid = static_cast<__mmask16>((1u << (rows_inside * kTile)) - 1u);
  return r;
}

// Per-tile fields, as tileRays.
COW_AVX512_TARGET [[gnu::always_inline]] inline void avx512TileRays(const RayGrid& g,
                                                                    const Avx512Rays& r, int tx,
                                                                    RTCRayHit16& rh) {
  const __m512 px = _mm512_add_ps(_mm512_set1_ps(static_cast<float>(tx * kTile)), r.lane_x);
  // Rounded as in the scalar path: a product, then a difference (no fused multiply-add).
  const __m512 cx = _mm512_sub_ps(_mm512_mul_ps(px, r.step_x), r.half_x);
  const int cols_inside = std::min(kTile, g.width - tx * kTile);
  const __mmask16 col_valid = static_cast<__mmask16>(0x1111u * ((1u << cols_inside) - 1u));
  const __mmask16 inside = r.row_valid & col_valid;
  _mm512_store_ps(rh.ray.dir_x, _mm512_add_ps(r.fx, _mm512_mul_ps(r.rx, cx)));
  _mm512_store_ps(rh.ray.dir_z, _mm512_add_ps(r.fz, _mm512_mul_ps(r.rz, cx)));
  _mm512_store_ps(rh.ray.tfar,
                  _mm512_mask_blend_ps(inside, _mm512_set1_ps(kOutsideTfar),
                                       _mm512_set1_ps(std::numeric_limits<float>::infinity())));
  const __m512i invalid = _mm512_set1_epi32(static_cast<int>(RTC_INVALID_GEOMETRY_ID));
  _mm512_store_si512(rh.hit.geomID, invalid);
  _mm512_store_si512(rh.hit.primID, invalid);
  const __m512 zero = _mm512_setzero_ps();
  _mm512_store_ps(rh.hit.u, zero);
  _mm512_store_ps(rh.hit.v, zero);
  _mm512_store_ps(rh.hit.Ng_x, zero);
  _mm512_store_ps(rh.hit.Ng_y, zero);
  _mm512_store_ps(rh.hit.Ng_z, zero);
}

// traceTiles, with the AVX-512 per-tile fields.
COW_AVX512_TARGET [[gnu::always_inline]] inline int avx512TraceTiles(const RenderScene::Impl& s,
                                                                     RTCIntersectContext& context,
                                                                     const RayGrid& g,
                                                                     const Avx512Rays& rays,
                                                                     int first, TracePackets& p) {
  const int count = packetsFrom(g, first);
  for (int k = 0; k < count; ++k) avx512TileRays(g, rays, first + k, p.rh[k]);
  traceTogether(s, context, p, count);
  return count;
}

// Byte `shift / 8` of each texel, as a float.
COW_AVX512_TARGET [[gnu::always_inline]] inline __m512 avx512Byte(__m512i texel, int shift) {
  return _mm512_cvtepi32_ps(
      _mm512_and_si512(_mm512_srl_epi32(texel, _mm_cvtsi32_si128(shift)), _mm512_set1_epi32(0xff)));
}

// One colour channel of the four texels, bilinearly blended with weights (ax, ay).
COW_AVX512_TARGET [[gnu::always_inline]] inline __m512 avx512Channel(__m512i t00, __m512i t01,
                                                                     __m512i t10, __m512i t11,
                                                                     int shift, __m512 ax,
                                                                     __m512 ay) {
  const __m512 c00 = avx512Byte(t00, shift), c01 = avx512Byte(t01, shift);
  const __m512 c10 = avx512Byte(t10, shift), c11 = avx512Byte(t11, shift);
  const __m512 top = _mm512_add_ps(c00, _mm512_mul_ps(ax, _mm512_sub_ps(c01, c00)));
  const __m512 bottom = _mm512_add_ps(c10, _mm512_mul_ps(ax, _mm512_sub_ps(c11, c10)));
  return _mm512_add_ps(top, _mm512_mul_ps(ay, _mm512_sub_ps(bottom, top)));
}

COW_AVX512_TARGET [[gnu::always_inline]] inline __m512 avx512Dot(__m512 ax, __m512 ay, __m512 az,
                                                                 __m512 bx, __m512 by, __m512 bz) {
  return _mm512_add_ps(_mm512_add_ps(_mm512_mul_ps(ax, bx), _mm512_mul_ps(ay, by)),
                       _mm512_mul_ps(az, bz));
}

// The 32-bit words at `index` and index + 1 of each lane, as two 64-bit gathers of 8 lanes each
// (half the loads of two 32-bit gathers), split into the first and second word of every lane.
COW_AVX512_TARGET [[gnu::always_inline]] inline void avx512GatherPairs(const void* words,
                                                                       __m512i index,
                                                                       __m512i& first,
                                                                       __m512i& second) {
  const __m512i low = _mm512_i32gather_epi64(_mm512_castsi512_si256(index), words, 4);
  const __m512i high = _mm512_i32gather_epi64(_mm512_extracti64x4_epi64(index, 1), words, 4);
  const __m512i even = _mm512_setr_epi32(0, 2, 4, 6, 8, 10, 12, 14, 16, 18, 20, 22, 24, 26, 28, 30);
  const __m512i odd = _mm512_setr_epi32(1, 3, 5, 7, 9, 11, 13, 15, 17, 19, 21, 23, 25, 27, 29, 31);
  first = _mm512_permutex2var_epi32(low, even, high);
  second = _mm512_permutex2var_epi32(low, odd, high);
}

// A packet's colour between its two steps: where its four texels are, their blend weights and
// the light.
struct Avx512Texels {
  __m512i i0, i1;  // first texel of the top and of the bottom pair
  __m512 ax, ay, scale;
};

// Depth and instance into `out`; with colour, everything but the texels into `texels`.
template <bool kColour>
COW_AVX512_TARGET [[gnu::always_inline]] inline void avx512Shade(const RenderScene::Impl& s,
                                                                 float pixel_area,
                                                                 const RTCRayHit16& rh,
                                                                 TileOut& out,
                                                                 Avx512Texels& texels) {
  const __m512i geom = _mm512_load_si512(rh.hit.geomID);
  const __mmask16 hit =
      _mm512_cmpneq_epi32_mask(geom, _mm512_set1_epi32(static_cast<int>(RTC_INVALID_GEOMETRY_ID)));
  const __m512i prim = _mm512_mask_blend_epi32(
      hit, _mm512_set1_epi32(static_cast<int>(s.triangles)), _mm512_load_si512(rh.hit.primID));
  const __m512 z = _mm512_maskz_mov_ps(hit, _mm512_load_ps(rh.ray.tfar));
  _mm512_store_ps(out.depth, z);

  // Most packets (four in five of a house's frames) see one triangle: its record is then one
  // load spread over the lanes, instead of a gather.
  const int first_prim = _mm_cvtsi128_si32(_mm512_castsi512_si128(prim));
  const bool one_triangle = _mm512_cmpneq_epi32_mask(prim, _mm512_set1_epi32(first_prim)) == 0;
  const __m512i one_record =
      one_triangle ? _mm512_castsi256_si512(_mm256_load_si256(
                         reinterpret_cast<const __m256i*>(s.shades.data() + first_prim)))
                   : _mm512_setzero_si512();
  // The triangle records' 8 words; otherwise gathered two words at a time.
  const __m512i rec = _mm512_slli_epi32(prim, 3);
  const float* base = reinterpret_cast<const float*>(s.shades.data());
  if constexpr (!kColour) {  // the packed word alone
    const __m512i packed =
        one_triangle ? _mm512_permutexvar_epi32(_mm512_set1_epi32(7), one_record)
                     : _mm512_i32gather_epi32(_mm512_add_epi32(rec, _mm512_set1_epi32(7)), base, 4);
    _mm512_store_si512(out.instance, _mm512_and_si512(packed, _mm512_set1_epi32(0xffffff)));
    return;
  }
  __m512i w[8];
  if (one_triangle) {
    for (int k = 0; k < 8; ++k) w[k] = _mm512_permutexvar_epi32(_mm512_set1_epi32(k), one_record);
  } else {
    for (int k = 0; k < 8; k += 2) avx512GatherPairs(base + k, rec, w[k], w[k + 1]);
  }
  const __m512 x0 = _mm512_castsi512_ps(w[0]), y0 = _mm512_castsi512_ps(w[1]);
  const __m512 dx1 = _mm512_castsi512_ps(w[2]), dy1 = _mm512_castsi512_ps(w[3]);
  const __m512 dx2 = _mm512_castsi512_ps(w[4]), dy2 = _mm512_castsi512_ps(w[5]);
  const __m512i offset = w[6], packed = w[7];
  _mm512_store_si512(out.instance, _mm512_and_si512(packed, _mm512_set1_epi32(0xffffff)));

  const __m512 nx = _mm512_load_ps(rh.hit.Ng_x), ny = _mm512_load_ps(rh.hit.Ng_y),
               nz = _mm512_load_ps(rh.hit.Ng_z);
  const __m512 dx = _mm512_load_ps(rh.ray.dir_x), dy = _mm512_load_ps(rh.ray.dir_y),
               dz = _mm512_load_ps(rh.ray.dir_z);
  const __m512 nd = avx512Dot(nx, ny, nz, dx, dy, dz);

  // The mipmap level (mipLevel) and the texture at it: width and height shifts less the level.
  const __m512i one = _mm512_set1_epi32(1);
  const __m512i shift_x = _mm512_and_si512(_mm512_srli_epi32(packed, 24), _mm512_set1_epi32(15));
  const __m512i shift_y = _mm512_srli_epi32(packed, 28);
  const __m512i levels = _mm512_min_epu32(shift_x, shift_y);
  const __m512 texel_area =
      _mm512_abs_ps(_mm512_sub_ps(_mm512_mul_ps(dx1, dy2), _mm512_mul_ps(dx2, dy1)));
  __m512 f2 = _mm512_div_ps(
      _mm512_mul_ps(_mm512_mul_ps(_mm512_mul_ps(z, z), _mm512_set1_ps(pixel_area)), texel_area),
      _mm512_abs_ps(nd));
  f2 = _mm512_max_ps(_mm512_min_ps(f2, _mm512_set1_ps(0x1p60f)), _mm512_set1_ps(0x1p-60f));
  // floor(log2 f2) from the exponent bits: f2 is a normal float here.
  const __m512i wanted = _mm512_srai_epi32(
      _mm512_sub_epi32(_mm512_srli_epi32(_mm512_castps_si512(f2), 23), _mm512_set1_epi32(126)), 1);
  const __m512i level = _mm512_min_epu32(_mm512_max_epi32(wanted, _mm512_setzero_si512()), levels);
  const __m512i width_shift = _mm512_sub_epi32(shift_x, level);
  const __m512i height_shift = _mm512_sub_epi32(shift_y, level);
  // mipOffset: (4 w h - (4 w h >> 2 l)) / 3 + 2 h - (2 h >> l); the first difference is a
  // multiple of 3, so its product with the inverse of 3 modulo 2^32 is the exact quotient.
  const __m512i area4 = _mm512_sllv_epi32(_mm512_set1_epi32(4), _mm512_add_epi32(shift_x, shift_y));
  const __m512i height2 = _mm512_sllv_epi32(_mm512_set1_epi32(2), shift_y);
  const __m512i level_offset = _mm512_add_epi32(
      _mm512_mullo_epi32(
          _mm512_sub_epi32(area4, _mm512_srlv_epi32(area4, _mm512_add_epi32(level, level))),
          _mm512_set1_epi32(static_cast<int>(0xAAAAAAABu))),
      _mm512_sub_epi32(height2, _mm512_srlv_epi32(height2, level)));
  const __m512i texture = _mm512_add_epi32(offset, level_offset);

  // Bilinear, wrapping texture lookup (scalar path: t.x0 + t.dx1 * u + t.dx2 * v, at the level).
  const __m512 u = _mm512_load_ps(rh.hit.u), v = _mm512_load_ps(rh.hit.v);
  const __m512 lo = _mm512_set1_ps(-1.0e7f), hi = _mm512_set1_ps(1.0e7f);
  __m512 x = _mm512_min_ps(
      _mm512_max_ps(_mm512_add_ps(_mm512_add_ps(x0, _mm512_mul_ps(dx1, u)), _mm512_mul_ps(dx2, v)),
                    lo),
      hi);
  __m512 y = _mm512_min_ps(
      _mm512_max_ps(_mm512_add_ps(_mm512_add_ps(y0, _mm512_mul_ps(dy1, u)), _mm512_mul_ps(dy2, v)),
                    lo),
      hi);
  // atLevel: 2^-level from its exponent bits; level 0 keeps x.
  const __mmask16 coarser = _mm512_cmpgt_epi32_mask(level, _mm512_setzero_si512());
  const __m512 level_scale =
      _mm512_castsi512_ps(_mm512_slli_epi32(_mm512_sub_epi32(_mm512_set1_epi32(127), level), 23));
  const __m512 half_texel = _mm512_set1_ps(0.5f);
  x = _mm512_mask_sub_ps(x, coarser, _mm512_mul_ps(_mm512_add_ps(x, half_texel), level_scale),
                         half_texel);
  y = _mm512_mask_sub_ps(y, coarser, _mm512_mul_ps(_mm512_add_ps(y, half_texel), level_scale),
                         half_texel);
  const __m512 xf = _mm512_roundscale_ps(x, _MM_FROUND_TO_NEG_INF | _MM_FROUND_NO_EXC);
  const __m512 yf = _mm512_roundscale_ps(y, _MM_FROUND_TO_NEG_INF | _MM_FROUND_NO_EXC);
  const __m512 ax = _mm512_sub_ps(x, xf), ay = _mm512_sub_ps(y, yf);
  const __m512i ix = _mm512_cvttps_epi32(xf), iy = _mm512_cvttps_epi32(yf);
  const __m512i width_mask = _mm512_sub_epi32(_mm512_sllv_epi32(one, width_shift), one);
  const __m512i height_mask = _mm512_sub_epi32(_mm512_sllv_epi32(one, height_shift), one);
  const __m512i x0i = _mm512_and_si512(ix, width_mask);
  const __m512i y0i = _mm512_and_si512(iy, height_mask);
  const __m512i y1i = _mm512_and_si512(_mm512_add_epi32(iy, one), height_mask);
  // Rows have width + 1 texels: index = level's first texel + y * (width + 1) + x.
  const __m512i i0 = _mm512_add_epi32(_mm512_add_epi32(texture, x0i),
                                      _mm512_add_epi32(_mm512_sllv_epi32(y0i, width_shift), y0i));
  const __m512i i1 = _mm512_add_epi32(_mm512_add_epi32(texture, x0i),
                                      _mm512_add_epi32(_mm512_sllv_epi32(y1i, width_shift), y1i));
  texels.i0 = i0;
  texels.i1 = i1;
  texels.ax = ax;
  texels.ay = ay;

  // lightFactor, with the same operation order.
  const __m512 nn = _mm512_add_ps(avx512Dot(nx, ny, nz, nx, ny, nz), _mm512_set1_ps(1e-30f));
  const __m512 dd = avx512Dot(dx, dy, dz, dx, dy, dz);
  const __m512 inv_n = _mm512_div_ps(_mm512_set1_ps(1.0f), _mm512_sqrt_ps(nn));
  __m512 sun = _mm512_mul_ps(
      avx512Dot(nx, ny, nz, _mm512_set1_ps(kSunX), _mm512_set1_ps(kSunY), _mm512_set1_ps(kSunZ)),
      inv_n);
  const __mmask16 away = _mm512_cmp_ps_mask(nd, _mm512_setzero_ps(), _CMP_GT_OQ);
  sun = _mm512_mask_sub_ps(sun, away, _mm512_setzero_ps(), sun);
  sun = _mm512_max_ps(sun, _mm512_setzero_ps());
  const __m512 head = _mm512_div_ps(_mm512_mul_ps(_mm512_abs_ps(nd), inv_n), _mm512_sqrt_ps(dd));
  const __m512 light = _mm512_add_ps(
      _mm512_add_ps(_mm512_set1_ps(kAmbient), _mm512_mul_ps(_mm512_set1_ps(kSun), sun)),
      _mm512_mul_ps(_mm512_set1_ps(kHeadlight), head));
  texels.scale = _mm512_sqrt_ps(light);
}

// The second step of a packet's colour: its texels, blended and lit, into `out`.
COW_AVX512_TARGET [[gnu::always_inline]] inline void avx512Blend(const RenderScene::Impl& s,
                                                                 const Avx512Texels& texels,
                                                                 TileOut& out) {
  __m512i t00, t01, t10, t11;
  avx512GatherPairs(s.texels.data(), texels.i0, t00, t01);
  avx512GatherPairs(s.texels.data(), texels.i1, t10, t11);
  const __m512 half = _mm512_set1_ps(0.5f), top = _mm512_set1_ps(255.0f);
  __m512i rgb = _mm512_setzero_si512();
  for (int shift = 0; shift < 24; shift += 8) {
    const __m512 c = avx512Channel(t00, t01, t10, t11, shift, texels.ax, texels.ay);
    const __m512 value = _mm512_min_ps(_mm512_add_ps(_mm512_mul_ps(c, texels.scale), half), top);
    rgb = _mm512_or_si512(rgb,
                          _mm512_sll_epi32(_mm512_cvttps_epi32(value), _mm_cvtsi32_si128(shift)));
  }
  _mm512_store_si512(out.rgb, rgb);
}

// Stores a packet into a tile row's images (`rows` of them inside the image), whose first
// pixel is that of the row's first tile.
template <bool kColour>
COW_AVX512_TARGET [[gnu::always_inline]] inline void avx512Store(const RayGrid& g, int tx, int rows,
                                                                 TileOut& out,
                                                                 const SlotImages& row_images) {
  if constexpr (kColour) {
    // Pack each row's four 0RGB words into 12 RGB bytes, in place.
    const __m512i pack = _mm512_broadcast_i32x4(
        _mm_setr_epi8(0, 1, 2, 4, 5, 6, 8, 9, 10, 12, 13, 14, -1, -1, -1, -1));
    _mm512_store_si512(out.rgb, _mm512_shuffle_epi8(_mm512_load_si512(out.rgb), pack));
  }
  const int x_begin = tx * kTile;
  const int n_x = std::min(kTile, g.width - x_begin);
  const __mmask8 word_mask = static_cast<__mmask8>((1u << n_x) - 1u);
  const __mmask16 byte_mask = static_cast<__mmask16>((1u << (3 * n_x)) - 1u);
  for (int r = 0; r < rows; ++r) {
    const size_t row = static_cast<size_t>(r) * g.width + x_begin;
    _mm_mask_storeu_ps(row_images.depth + row, word_mask, _mm_load_ps(out.depth + r * kTile));
    _mm_mask_storeu_epi16(row_images.instance + row, word_mask,
                          _mm_cvtepi32_epi16(_mm_load_si128(
                              reinterpret_cast<const __m128i*>(out.instance + r * kTile))));
    if constexpr (kColour)
      _mm_mask_storeu_epi8(row_images.rgb + row * 3, byte_mask,
                           _mm_load_si128(reinterpret_cast<const __m128i*>(out.rgb + r * kTile)));
  }
}

// Copies `bytes` to `to` with streaming stores where `to` is 64-byte aligned: the frames of a
// batch (about 450 kB a slot) are not read again this call, and storing them through the
// cache evicted the BVH that the next packets are traced through.
COW_AVX512_TARGET inline void avx512Stream(void* to, const void* from, size_t bytes) {
  auto* d = static_cast<uint8_t*>(to);
  const auto* f = static_cast<const uint8_t*>(from);
  const size_t head = std::min(bytes, (64 - reinterpret_cast<uintptr_t>(d) % 64) % 64);
  std::memcpy(d, f, head);
  size_t i = head;
  for (; i + 64 <= bytes; i += 64)
    _mm512_stream_si512(reinterpret_cast<__m512i*>(d + i), _mm512_loadu_si512(f + i));
  std::memcpy(d + i, f + i, bytes - i);
}

// The second step of a trace's `count` packets, tiles `first`.. of the row: blended and stored.
COW_AVX512_TARGET [[gnu::always_inline]] inline void avx512BlendAndStore(
    const RenderScene::Impl& s, const RayGrid& g, int rows, int first, int count,
    const Avx512Texels* texels, TileOut* out, const SlotImages& row_images) {
  for (int k = 0; k < count; ++k) {
    avx512Blend(s, texels[k], out[k]);
    avx512Store<true>(g, first + k, rows, out[k], row_images);
  }
}

template <bool kColour>
COW_AVX512_TARGET void renderTileRowAvx512(const RenderScene::Impl& s, const RayGrid& g,
                                           const View& v, int ty, const SlotImages& img) {
  RTCIntersectContext context = coherentContext();
  TracePackets p = tracePackets(g, v, ty);
  TileOut out[kPacketsPerTrace];
  const Avx512Rays rays = avx512Rays(g, v, ty);
  RowBlock& block = rowBlock(g.width);
  const SlotImages row_images = block.images();
  const int rows = std::min(kTile, g.height - ty * kTile);
  // A trace's last loads miss the cache and start long chains of work, which run beside the next
  // trace: with colour its texels, which are read after the next trace; without colour its
  // triangle records, which are read (and its packets stored) after it, from a second buffer.
  Avx512Texels texels[kPacketsPerTrace];
  int shaded_first = 0, shaded_count = 0;
  if constexpr (!kColour) {
    TracePackets traced[2] = {p, p};
    for (int first = 0; first < g.tiles_x + kPacketsPerTrace; first += kPacketsPerTrace) {
      const int t = first / kPacketsPerTrace;
      if (first < g.tiles_x) avx512TraceTiles(s, context, g, rays, first, traced[t & 1]);
      for (int k = 0; k < shaded_count; ++k) {
        avx512Shade<false>(s, g.step_x * g.step_y, traced[(t - 1) & 1].rh[k], out[k], texels[k]);
        avx512Store<false>(g, shaded_first + k, rows, out[k], row_images);
      }
      shaded_first = first;
      shaded_count = packetsFrom(g, first);
    }
  } else {
    for (int first = 0; first < g.tiles_x; first += kPacketsPerTrace) {
      const int count = avx512TraceTiles(s, context, g, rays, first, p);
      avx512BlendAndStore(s, g, rows, shaded_first, shaded_count, texels, out, row_images);
      for (int k = 0; k < count; ++k)
        avx512Shade<true>(s, g.step_x * g.step_y, p.rh[k], out[k], texels[k]);
      shaded_first = first;
      shaded_count = count;
    }
    avx512BlendAndStore(s, g, rows, shaded_first, shaded_count, texels, out, row_images);
  }
  copyRowOut<kColour>(g, ty, rows, block, img, avx512Stream);
  // Streaming stores are ordered only by a fence: the frames are complete before the task ends.
  _mm_sfence();
}

COW_AVX512_TARGET int64_t intersectTileRowAvx512(const RenderScene::Impl& s, const RayGrid& g,
                                                 const View& v, int ty) {
  RTCIntersectContext context = coherentContext();
  TracePackets p = tracePackets(g, v, ty);
  int64_t hits = 0;
  const Avx512Rays rays = avx512Rays(g, v, ty);
  const __m512i invalid = _mm512_set1_epi32(static_cast<int>(RTC_INVALID_GEOMETRY_ID));
  for (int first = 0; first < g.tiles_x; first += kPacketsPerTrace) {
    const int count = avx512TraceTiles(s, context, g, rays, first, p);
    for (int k = 0; k < count; ++k)
      hits += __builtin_popcount(
          _mm512_cmpneq_epi32_mask(_mm512_load_si512(p.rh[k].hit.geomID), invalid));
  }
  return hits;
}

#pragma GCC diagnostic pop
#endif  // COW_RENDER_AVX512

using RenderRowFn = void (*)(const RenderScene::Impl&, const RayGrid&, const View&, int,
                             const SlotImages&);
using IntersectRowFn = int64_t (*)(const RenderScene::Impl&, const RayGrid&, const View&, int);

bool hasAvx512() {
#if COW_RENDER_AVX512
  static const bool has = __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512dq") &&
                          __builtin_cpu_supports("avx512bw") && __builtin_cpu_supports("avx512vl");
  return has;
#else
  return false;
#endif
}

std::atomic<bool> force_portable{false};

bool useAvx512() { return hasAvx512() && !force_portable.load(std::memory_order_relaxed); }

RenderRowFn renderRow(bool colour) {
#if COW_RENDER_AVX512
  if (useAvx512()) return colour ? renderTileRowAvx512<true> : renderTileRowAvx512<false>;
#endif
  return colour ? renderTileRowScalar<true> : renderTileRowScalar<false>;
}

IntersectRowFn intersectRow() {
#if COW_RENDER_AVX512
  if (useAvx512()) return intersectTileRowAvx512;
#endif
  return intersectTileRowScalar;
}

// The slots to render and where their inputs are; columns the table lacks take defaults.
struct Batch {
  const Pose* poses;
  const int32_t* active;       // nullptr: all active
  const int32_t* scene_index;  // nullptr: scene 0
  int32_t capacity;
  std::vector<int32_t> order;  // the slots in the order their views are traced (traceOrder)
};

// The bits of v (16 of them) spread to the even bits of the result: one axis of a Morton code.
uint32_t spreadBits(uint32_t v) {
  v &= 0xffffu;
  v = (v | (v << 8)) & 0x00ff00ffu;
  v = (v | (v << 4)) & 0x0f0f0f0fu;
  v = (v | (v << 2)) & 0x33333333u;
  v = (v | (v << 1)) & 0x55555555u;
  return v;
}

// Slots in the order their views are traced: by scene, then in Morton order of the 1 m floor
// cell each view looks at (2 m ahead of the camera). Views traced one after the other then
// read many of the same BVH nodes and triangles while they are still in the core's cache (at
// B = 256 in one house, 2% more frames a second than in slot order). Each view's pixels do not
// depend on the order.
std::vector<int32_t> traceOrder(const Batch& b) {
  constexpr float kCell = 1.0f, kAhead = 2.0f;
  std::vector<uint64_t> keys(static_cast<size_t>(b.capacity));
  for (int32_t slot = 0; slot < b.capacity; ++slot) {
    const Pose& p = b.poses[slot];
    const Vec3f f = forwardOf(p.yaw);
    // Cells offset by 2^15: any floor within 32 km of the origin keeps its order.
    auto cell = [](float x) {
      const float c = std::floor(x / kCell) + 32768.0f;
      return c >= 0.0f ? static_cast<uint32_t>(std::min(c, 65535.0f)) : 0u;  // NaN: 0 too
    };
    const uint64_t morton =
        spreadBits(cell(p.position.x + kAhead * f.x)) |
        (static_cast<uint64_t>(spreadBits(cell(p.position.z + kAhead * f.z))) << 1);
    const uint64_t scene =
        b.scene_index != nullptr ? static_cast<uint32_t>(b.scene_index[slot]) : 0;
    keys[static_cast<size_t>(slot)] = scene << 32 | morton;
  }
  std::vector<int32_t> order(static_cast<size_t>(b.capacity));
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](int32_t x, int32_t y) {
    return keys[static_cast<size_t>(x)] < keys[static_cast<size_t>(y)];
  });
  return order;
}

Batch batchOf(std::span<const RenderScene* const> scenes, const Table& table) {
  Batch b{};
  b.capacity = table.capacity();
  b.poses = table.get(kTruePose).data();
  b.active = table.has(kActive.name) ? table.get(kActive).data() : nullptr;
  b.scene_index = table.has(kSceneIndex.name) ? table.get(kSceneIndex).data() : nullptr;
  // Checked once here so that the parallel loop can trust every index.
  for (int32_t slot = 0; slot < b.capacity; ++slot) {
    if (b.active != nullptr && b.active[slot] == 0) continue;
    const int32_t k = b.scene_index != nullptr ? b.scene_index[slot] : 0;
    COW_ASSERT(k >= 0 && static_cast<size_t>(k) < scenes.size() && scenes[k] != nullptr);
  }
  b.order = traceOrder(b);
  return b;
}

// Grain of the parallel loop over (slot, tile row): a few rows of 224 / 4 packets each.
inline constexpr int32_t kRowsPerTask = 2;

}  // namespace

void setPortableRenderKernels(bool portable) { force_portable.store(portable); }
const char* renderKernelName() { return useAvx512() ? "avx512" : "portable"; }

void checkCamera(const Camera& camera) {
  if (camera.width < 1 || camera.width > 8192 || camera.height < 1 || camera.height > 8192)
    throw Error("camera", "size " + std::to_string(camera.width) + "x" +
                              std::to_string(camera.height) + " is not 1..8192 pixels a side");
  if (!(camera.hfov_rad > 0.0f && camera.hfov_rad < kPi))
    throw Error("camera", "horizontal field of view " + std::to_string(radToDeg(camera.hfov_rad)) +
                              " degrees is not in (0, 180)");
  if (!std::isfinite(camera.camera_height))
    throw Error("camera", "height above the floor is not a finite number");
}

void addRenderColumns(const Camera& camera, Table& table, bool rgb) {
  checkCamera(camera);
  if (rgb) {
    table.add(kRgb, {camera.height, camera.width, 3});
    for (int32_t& wanted : table.add(kRgbWanted)) wanted = 1;
  }
  table.add(kDepth, {camera.height, camera.width});
  table.add(kInstance, {camera.height, camera.width});
}

void renderSystem(const Camera& camera, std::span<const RenderScene* const> scenes, Table& table,
                  std::span<const int32_t> only) {
  const RayGrid g = rayGrid(camera);
  const Batch b = batchOf(scenes, table);
  COW_ASSERT(only.empty() || only.size() == static_cast<size_t>(b.capacity));
  const int64_t pixels = static_cast<int64_t>(g.width) * g.height;
  const bool colour = table.has(kRgb.name);
  if (colour) COW_ASSERT(table.info(kRgb.name).elements_per_slot == pixels * 3);
  COW_ASSERT(table.info(kDepth.name).elements_per_slot == pixels);
  COW_ASSERT(table.info(kInstance.name).elements_per_slot == pixels);
  uint8_t* rgb = colour ? table.get(kRgb).data() : nullptr;
  const ColourSlots coloured = colourSlots(table);
  float* depth = table.get(kDepth).data();
  InstanceId* instance = table.get(kInstance).data();
  // The slots whose depth change failure_check judges this tick, when render measures it.
  const bool measure = table.has(kDepthChange.name);
  if (measure) COW_ASSERT(table.info(kDepthChange.name).elements_per_slot == g.tiles_y);
  DepthChange* depth_change = measure ? table.get(kDepthChange).data() : nullptr;
  std::vector<uint8_t> judged(measure ? static_cast<size_t>(b.capacity) : 0);
  for (size_t slot = 0; slot < judged.size(); ++slot)
    judged[slot] = judgesDepthChange(table, static_cast<int32_t>(slot)) ? 1 : 0;

  const int32_t rows = g.tiles_y;
  const RenderRowFn colour_row = renderRow(true), plain_row = renderRow(false);
  tbb::parallel_for(
      tbb::blocked_range<int32_t>(0, b.capacity * rows, kRowsPerTask),
      traced([&](const tbb::blocked_range<int32_t>& range) {
        for (int32_t item = range.begin(); item < range.end(); ++item) {
          const int32_t slot = b.order[static_cast<size_t>(item / rows)], ty = item % rows;
          if (b.active != nullptr && b.active[slot] == 0) continue;
          if (!only.empty() && only[static_cast<size_t>(slot)] == 0) continue;
          const RenderScene* scene = scenes[b.scene_index != nullptr ? b.scene_index[slot] : 0];
          const size_t base = static_cast<size_t>(slot) * static_cast<size_t>(pixels);
          const bool shaded = coloured(slot);
          SlotImages img{shaded ? rgb + 3 * base : nullptr, depth + base, instance + base};
          if (measure && judged[static_cast<size_t>(slot)] != 0)
            img.depth_change = depth_change + static_cast<size_t>(slot) * rows;
          (shaded ? colour_row : plain_row)(scene->impl(), g,
                                            viewOf(b.poses[slot], g.camera_height), ty, img);
        }
      }));
}

int64_t intersectSystem(const Camera& camera, std::span<const RenderScene* const> scenes,
                        const Table& table) {
  const RayGrid g = rayGrid(camera);
  const Batch b = batchOf(scenes, table);
  const int32_t rows = g.tiles_y;
  const IntersectRowFn intersect_row = intersectRow();
  std::atomic<int64_t> hits{0};
  tbb::parallel_for(
      tbb::blocked_range<int32_t>(0, b.capacity * rows, kRowsPerTask),
      traced([&](const tbb::blocked_range<int32_t>& range) {
        int64_t local = 0;
        for (int32_t item = range.begin(); item < range.end(); ++item) {
          const int32_t slot = b.order[static_cast<size_t>(item / rows)], ty = item % rows;
          if (b.active != nullptr && b.active[slot] == 0) continue;
          const RenderScene* scene = scenes[b.scene_index != nullptr ? b.scene_index[slot] : 0];
          local += intersect_row(scene->impl(), g, viewOf(b.poses[slot], g.camera_height), ty);
        }
        hits.fetch_add(local, std::memory_order_relaxed);
      }));
  return hits.load();
}

void renderView(const Camera& camera, const RenderScene& scene, const Pose& pose,
                std::span<uint8_t> rgb, std::span<float> depth, std::span<InstanceId> instance) {
  const RayGrid g = rayGrid(camera);
  const size_t pixels = static_cast<size_t>(g.width) * static_cast<size_t>(g.height);
  COW_ASSERT(rgb.size() == pixels * 3 && depth.size() == pixels && instance.size() == pixels);
  const SlotImages img{rgb.data(), depth.data(), instance.data()};
  const View v = viewOf(pose, g.camera_height);
  const RenderRowFn render_row = renderRow(true);
  tbb::parallel_for(tbb::blocked_range<int32_t>(0, g.tiles_y, kRowsPerTask),
                    traced([&](const tbb::blocked_range<int32_t>& range) {
                      for (int32_t ty = range.begin(); ty < range.end(); ++ty)
                        render_row(scene.impl(), g, v, ty, img);
                    }));
}

int32_t firstHitInstance(const RenderScene& scene, Vec3f origin, Vec3f direction, float t_max) {
  const RenderScene::Impl& s = scene.impl();
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  RTCRayHit rh{};
  rh.ray.org_x = origin.x;
  rh.ray.org_y = origin.y;
  rh.ray.org_z = origin.z;
  rh.ray.dir_x = direction.x;
  rh.ray.dir_y = direction.y;
  rh.ray.dir_z = direction.z;
  rh.ray.tnear = 0.0f;
  rh.ray.tfar = t_max;
  rh.ray.mask = 0xFFFFFFFFu;
  rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
  rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
  rtcIntersect1(s.bvh, &context, &rh);
  if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) return 0;
  return static_cast<int32_t>(s.shades[rh.hit.primID].instance_shape & kMaxInstance);
}

}  // namespace cow
