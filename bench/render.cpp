// Render throughput: full RGB + depth + instance frames/s against batch size, and on the same
// rays the intersect-only rate, so the cost of shading and writing is a ratio from one run.
// Then the sensor noise step on the rendered frames (habitat-like: RGB and depth), its time per
// frame against render's, RGB and depth apart. Runs on a generated house
// (bench/bench_scene.hpp). Prints two JSON lines per batch size, after one line per BVH build
// quality (build time, frames/s at batch 64, and whether its frames are the high quality's).
// Usage: bench_render [seconds per measurement, default 1] [batch sizes, default 1,16,64,256]
// With COW_BENCH_PORTABLE=1 in the environment it measures the portable pixel and noise kernels.
#include <tbb/info.h>

#include <time.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <span>
#include <vector>

#include "bench/bench_scene.hpp"
#include "bench/bench_util.hpp"
#include "components/camera.hpp"
#include "components/episode.hpp"
#include "components/observation.hpp"
#include "components/pose.hpp"
#include "engine/config.hpp"
#include "engine/table.hpp"
#include "systems/render.hpp"
#include "systems/sensor_noise.hpp"

namespace {

// CPU seconds of the whole process (all threads): on a machine shared with other work this
// counts only the time the benchmark actually ran, so the ratio of two is steadier.
double cpuNow() {
  timespec t{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
}

}  // namespace

int main(int argc, char** argv) {
  using namespace cow;
  const double seconds = argc > 1 ? std::atof(argv[1]) : 1.0;
  std::vector<int32_t> batches = {1, 16, 64, 256};
  if (argc > 2) {
    const auto parsed = bench::parseBatchList("bench_render", argv[2]);
    if (!parsed) return 2;
    batches = *parsed;
  }
  const char* portable = std::getenv("COW_BENCH_PORTABLE");
  if (portable != nullptr && std::strcmp(portable, "1") == 0) {
    setPortableRenderKernels(true);
    setPortableSensorNoiseKernels(true);
  }
  const bench::BenchHouse house = bench::benchHouse();
  const double t_build = bench::now();
  const RenderScene render_scene(house.scene);
  const double build_s = bench::now() - t_build;
  const RenderScene* scenes[] = {&render_scene};
  const Camera camera;  // 224 x 224, HFOV 90
  const int64_t rays_per_frame = static_cast<int64_t>(camera.width) * camera.height;
  std::printf(
      "{\"bench\":\"render_scene\",\"house\":\"%s\",\"triangles\":%lld,\"build_s\":%.3f,"
      "\"threads\":%d,"
      "\"kernel\":\"%s\"}\n",
      house.scene.name.c_str(), static_cast<long long>(render_scene.triangleCount()), build_s,
      tbb::info::default_concurrency(), renderKernelName());

  // The BVH qualities: build time (median of three builds) and frames/s at batch 64, the
  // qualities alternating; and where each draws other pixels than the high quality.
  {
    struct Quality {
      BvhQuality quality;
      const char* name;
      std::unique_ptr<RenderScene> scene;
      double build_s = 0, render_s = 0;
      int64_t frames = 0;
      // Pixels that differ from the high quality's frames.
      int64_t depth_differs = 0, instance_differs = 0, rgb_differs = 0;
      double max_depth_difference = 0;
    };
    std::vector<Quality> qualities;
    qualities.push_back({BvhQuality::kHigh, "high", nullptr});
    qualities.push_back({BvhQuality::kMedium, "medium", nullptr});
    qualities.push_back({BvhQuality::kLow, "low", nullptr});
    for (Quality& q : qualities) {
      std::vector<double> builds;
      for (int i = 0; i < 3; ++i) {
        const double t0 = bench::now();
        q.scene = std::make_unique<RenderScene>(house.scene, q.quality);
        builds.push_back(bench::now() - t0);
      }
      std::sort(builds.begin(), builds.end());
      q.build_s = builds[1];
    }
    constexpr int32_t kBatch = 64;
    Table table(kBatch);
    bench::addRenderSlots(camera, house.navmesh, table);
    const auto draw = [&](const Quality& q) {
      const RenderScene* one[] = {q.scene.get()};
      renderSystem(camera, one, table);
    };
    draw(qualities[0]);
    const std::vector<uint8_t> rgb(table.get(kRgb).begin(), table.get(kRgb).end());
    const std::vector<float> depth(table.get(kDepth).begin(), table.get(kDepth).end());
    const std::vector<InstanceId> instance(table.get(kInstance).begin(),
                                           table.get(kInstance).end());
    for (Quality& q : qualities) {
      draw(q);
      const std::span<const float> d = table.get(kDepth);
      const std::span<const InstanceId> id = table.get(kInstance);
      const std::span<const uint8_t> c = table.get(kRgb);
      for (size_t i = 0; i < depth.size(); ++i) {
        q.depth_differs += std::memcmp(&d[i], &depth[i], sizeof(float)) != 0;
        q.instance_differs += id[i] != instance[i];
        q.rgb_differs += c[3 * i] != rgb[3 * i] || c[3 * i + 1] != rgb[3 * i + 1] ||
                         c[3 * i + 2] != rgb[3 * i + 2];
        q.max_depth_difference =
            std::max(q.max_depth_difference, static_cast<double>(std::abs(d[i] - depth[i])));
      }
    }
    while (qualities[0].render_s < seconds || qualities[0].frames < 4 * kBatch)
      for (Quality& q : qualities) {
        const double t0 = bench::now();
        draw(q);
        q.render_s += bench::now() - t0;
        q.frames += kBatch;
      }
    const double high_fps = static_cast<double>(qualities[0].frames) / qualities[0].render_s;
    for (const Quality& q : qualities) {
      const double fps = static_cast<double>(q.frames) / q.render_s;
      std::printf(
          "{\"bench\":\"render_bvh_quality\",\"quality\":\"%s\",\"build_s\":%.3f,"
          "\"batch\":%d,\"render_fps\":%.1f,\"fps_over_high\":%.3f,"
          "\"build_over_high\":%.3f,\"pixels\":%zu,\"depth_differs\":%lld,"
          "\"max_depth_difference_m\":%.3g,\"instance_differs\":%lld,\"rgb_differs\":%lld}\n",
          q.name, q.build_s, kBatch, fps, fps / high_fps, q.build_s / qualities[0].build_s,
          depth.size(), static_cast<long long>(q.depth_differs), q.max_depth_difference,
          static_cast<long long>(q.instance_differs), static_cast<long long>(q.rgb_differs));
    }
    std::fflush(stdout);
  }

  for (int32_t batch : batches) {
    Table table(batch);
    bench::addRenderSlots(camera, house.navmesh, table);
    renderSystem(camera, scenes, table);  // warm caches and the thread pool
    int64_t hits = intersectSystem(camera, scenes, table);

    // Alternate the three so that load from other processes hits them alike: full frames,
    // intersection only, and depth and instance only (no slot wants colour, as in a run where
    // nothing reads it).
    double render_s = 0, intersect_s = 0, plain_s = 0, render_cpu = 0, intersect_cpu = 0;
    int64_t frames = 0;
    const std::span<int32_t> wanted = table.get(kRgbWanted);
    while (render_s + intersect_s < 2 * seconds || frames < 4 * batch) {
      const double t0 = bench::now(), c0 = cpuNow();
      renderSystem(camera, scenes, table);
      const double t1 = bench::now(), c1 = cpuNow();
      hits += intersectSystem(camera, scenes, table);
      const double t2 = bench::now(), c2 = cpuNow();
      std::fill(wanted.begin(), wanted.end(), 0);
      const double t3 = bench::now();
      renderSystem(camera, scenes, table);
      plain_s += bench::now() - t3;
      std::fill(wanted.begin(), wanted.end(), 1);
      render_s += t1 - t0;
      intersect_s += t2 - t1;
      render_cpu += c1 - c0;
      intersect_cpu += c2 - c1;
      frames += batch;
    }
    const double render_fps = frames / render_s, intersect_fps = frames / intersect_s;
    const double plain_fps = frames / plain_s;
    std::printf(
        "{\"bench\":\"render\",\"batch\":%d,\"width\":%d,\"height\":%d,\"frames\":%lld,"
        "\"render_fps\":%.1f,\"render_mrays_s\":%.2f,\"intersect_fps\":%.1f,"
        "\"intersect_mrays_s\":%.2f,\"render_over_intersect\":%.3f,"
        "\"render_over_intersect_cpu_time\":%.3f,\"hit_fraction\":%.3f,"
        "\"depth_instance_fps\":%.1f,\"depth_instance_over_intersect\":%.3f}\n",
        batch, camera.width, camera.height, static_cast<long long>(frames), render_fps,
        render_fps * rays_per_frame * 1e-6, intersect_fps, intersect_fps * rays_per_frame * 1e-6,
        render_fps / intersect_fps, intersect_cpu / render_cpu,
        static_cast<double>(hits) / (static_cast<double>(frames + batch) * rays_per_frame),
        plain_fps, plain_fps / intersect_fps);
    std::fflush(stdout);

    // The noise is drawn into freshly rendered frames each round, as in the tick.
    const SensorNoiseConfig noise = presetConfig("habitat-like").sensor_noise;
    SensorNoiseConfig rgb_only = noise, depth_only = noise;
    rgb_only.depth = false;
    depth_only.rgb = false;
    addSensorNoiseColumns(noise, table);
    for (int32_t s = 0; s < batch; ++s) resetSensorNoise(table, s, 1, s);
    SensorNoiseSystem rgb_noise(rgb_only, camera), depth_noise(depth_only, camera);
    double drawn_s = 0, rgb_s = 0, depth_s = 0;
    int64_t noisy_frames = 0;
    while (drawn_s < seconds || noisy_frames < 4 * batch) {
      const double t0 = bench::now();
      renderSystem(camera, scenes, table);
      const double t1 = bench::now();
      rgb_noise.run(table);
      const double t2 = bench::now();
      depth_noise.run(table);
      const double t3 = bench::now();
      drawn_s += t1 - t0;
      rgb_s += t2 - t1;
      depth_s += t3 - t2;
      noisy_frames += batch;
    }
    std::printf(
        "{\"bench\":\"sensor_noise\",\"batch\":%d,\"kernel\":\"%s\",\"frames\":%lld,"
        "\"render_us_per_frame\":%.1f,\"rgb_noise_us_per_frame\":%.1f,"
        "\"depth_noise_us_per_frame\":%.1f,\"noise_over_render\":%.4f}\n",
        batch, sensorNoiseKernelName(), static_cast<long long>(noisy_frames),
        1e6 * drawn_s / static_cast<double>(noisy_frames),
        1e6 * rgb_s / static_cast<double>(noisy_frames),
        1e6 * depth_s / static_cast<double>(noisy_frames), (rgb_s + depth_s) / drawn_s);
    std::fflush(stdout);
  }
  return 0;
}
