// The render system: ray-cast RGB, depth and instance images for every active slot at its true
// pose with Embree 3. One RenderScene (BVH + shading tables) per loaded house, shared read-only.
#pragma once

#include <cstdint>
#include <memory>
#include <span>
#include <string>

#include "components/camera.hpp"
#include "components/observation.hpp"
#include "components/pose.hpp"
#include "engine/table.hpp"
#include "engine/trace.hpp"
#include "scenes/scene.hpp"

namespace cow {

// A house made ready to ray-cast: its BVH (static, high build quality) on the process-wide
// Embree device, a flat 32-byte shading record per triangle (texture coordinates in texels,
// texture, instance id) and one pool of texels with each material's Kd multiplied in, every
// texture with its mipmap.
// Immutable once built; any number of threads may render from it at once.
// How thoroughly the BVH is built: Embree's high quality (spatial splits) traces fastest and
// builds slowest; medium (binned SAH) and low (Morton codes) build faster. Every quality finds the
// same nearest hits (bench_render compares the frames).
enum class BvhQuality { kLow, kMedium, kHigh };

class RenderScene {
 public:
  // Triangles whose material opacity is below 0.5 are left out. Textures are converted once to
  // power-of-two RGBA8 (at most 1024 texels a side) so that wrapping is a bit mask, and given
  // a mipmap: levels of half the sides, down to one texel on the shorter, each texel the mean
  // of four in linear light (texels are gamma-2 encoded).
  // Throws cow::Error(scene.name, ...) when the scene refers to a vertex, material or texture
  // it does not have, a texture's pixels do not match its size, or an instance id is outside
  // 0..65535.
  // `trace_track`: where cow profile's trace shows the build's phases.
  explicit RenderScene(const Scene& scene, BvhQuality quality = BvhQuality::kMedium,
                       int32_t trace_track = TraceRecorder::kHouseTrack);
  ~RenderScene();
  RenderScene(RenderScene&&) noexcept;
  RenderScene& operator=(RenderScene&&) noexcept;

  const std::string& name() const;
  int64_t triangleCount() const;  // triangles in the BVH (the opaque ones)

  struct Impl;  // defined in render.cpp
  const Impl& impl() const { return *impl_; }

 private:
  std::unique_ptr<Impl> impl_;
};

// Throws cow::Error("camera", ...) unless the size is 1..8192 pixels a side, the field of view
// is in (0, 180) degrees and the height is finite.
void checkCamera(const Camera& camera);

// Adds the kRgb [H,W,3] and kRgbWanted (every slot 1) columns unless `rgb` is false, and kDepth
// [H,W] and kInstance [H,W], for the camera (checked).
void addRenderColumns(const Camera& camera, Table& table, bool rgb = true);

// For every active slot: RGB, depth and instance at the slot's true pose, written into the
// slot's kRgb / kDepth / kInstance images. Colour is the bilinear texture times Kd, from the
// mipmap level whose texels come nearest to the pixel's footprint on the surface (level 0 while
// a pixel covers under 2 texels, so near surfaces keep every texel), lit by a fixed sun, a
// headlight and ambient on the geometric normal turned to the camera, gamma-2 encoded; a miss
// is black. Rays go out in 4x4-pixel packets (rtcIntersect16, coherent). Reads
// kTruePose, kActive (absent: every slot is active) and kSceneIndex (absent: scene 0), which must
// index `scenes`. Inactive slots' images are left as they are. Each pixel depends only on its own
// slot's pose, so the output does not change with the thread count or with which other slots are in
// the batch. `only`, when given ([capacity]), renders just the slots where it is non-zero. A
// slot gets colour where the table has kRgb and its kRgbWanted (absent: every slot) is non-zero;
// the others get depth and instance only (the same values): no texture or light is computed,
// which a run whose readers need no colour, or only some slots', is the faster for. Where the
// table has kDepthChange, each slot failure_check judges this tick (judgesDepthChange) gets the
// change of every tile row's depth against the frame it replaces, before it is replaced.
void renderSystem(const Camera& camera, std::span<const RenderScene* const> scenes, Table& table,
                  std::span<const int32_t> only = {});

// The same rays as renderSystem, intersection only: nothing is shaded or written. Returns how
// many rays hit something. For measuring the shading overhead.
int64_t intersectSystem(const Camera& camera, std::span<const RenderScene* const> scenes,
                        const Table& table);

// One view into caller-owned images: rgb [H*W*3], depth [H*W], instance [H*W]. For tools and
// tests; renderSystem produces the same pixels.
void renderView(const Camera& camera, const RenderScene& scene, const Pose& pose,
                std::span<uint8_t> rgb, std::span<float> depth, std::span<InstanceId> instance);

// The pixel kernels: AVX-512 where the CPU has it, else portable C++. Forcing the portable ones
// is for tests and benchmarks that compare the two; the choice is read at each call.
void setPortableRenderKernels(bool portable);
const char* renderKernelName();  // "avx512" or "portable"

// The instance id of the first opaque triangle a ray from `origin` along `direction` (unit
// length) meets within t_max metres, 0 when it meets none. One scalar ray: for queries such as
// line of sight, not for images. Safe to call from any number of threads.
int32_t firstHitInstance(const RenderScene& scene, Vec3f origin, Vec3f direction, float t_max);

}  // namespace cow
