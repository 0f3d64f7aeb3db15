// cow render HOUSE [--pose x,z,yaw] --out PREFIX: what an agent standing in the house sees, as
// PREFIX_rgb.png, PREFIX_depth.png (colour-mapped) and PREFIX_instance.png (one colour per id).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "components/camera.hpp"
#include "engine/error.hpp"
#include "engine/rng.hpp"
#include "run/houses.hpp"
#include "scenes/navmesh.hpp"
#include "systems/render.hpp"
#include "tools/commands.hpp"
#include "tools/common.hpp"

namespace cow::tools {
namespace {

struct RenderOptions {
  std::string house;
  std::string pose;  // "x,z,yaw_deg"
  std::string out;
  int32_t width = 224, height = 224;
  float hfov_deg = 90.0f;
  CatalogOptions catalog;
};

struct Images {
  std::vector<uint8_t> rgb;
  std::vector<float> depth;
  std::vector<InstanceId> instance;
};

Images renderAt(const Camera& camera, const RenderScene& scene, const Pose& pose) {
  const size_t n = static_cast<size_t>(camera.width) * static_cast<size_t>(camera.height);
  Images images{std::vector<uint8_t>(n * 3), std::vector<float>(n), std::vector<InstanceId>(n)};
  renderView(camera, scene, pose, images.rgb, images.depth, images.instance);
  return images;
}

// The pose --pose names; a position outside the house (by more than a metre) or a yaw that is not
// a finite angle is refused, so the renderer only ever sees rays it can trace.
// Checked before the navmesh is built, so that a bad flag is the only line printed.
Pose parsePose(const std::string& text, const Scene& scene) {
  float x = 0, z = 0, yaw_deg = 0;
  char tail = 0;
  if (std::sscanf(text.c_str(), "%f,%f,%f%c", &x, &z, &yaw_deg, &tail) != 3)
    throw Error("--pose", "expected x,z,yaw_deg (metres, metres, degrees), got '" + text + "'");
  const Aabb& b = scene.bounds;
  constexpr float kMargin = 1.0f;
  const bool inside = x >= b.lo.x - kMargin && x <= b.hi.x + kMargin && z >= b.lo.z - kMargin &&
                      z <= b.hi.z + kMargin;  // false for NaN
  if (!inside) {
    char box[160];
    std::snprintf(box, sizeof box, "x %.2f..%.2f, z %.2f..%.2f", b.lo.x, b.hi.x, b.lo.z, b.hi.z);
    throw Error("--pose", "position (" + text.substr(0, text.rfind(',')) +
                              ") is outside the house (" + box + ")");
  }
  if (!(std::abs(yaw_deg) <= 1e6f)) throw Error("--pose", "yaw must be a finite angle in degrees");
  return Pose{{x, 0.0f, z}, degToRad(yaw_deg)};
}

// How furnished a view looks: distinct benchmark categories in it, then furniture instances,
// each counted when it covers at least 0.2% of the image.
int32_t furnishedScore(const Scene& scene, const std::vector<InstanceId>& instance) {
  std::map<int32_t, int32_t> pixels;
  for (int32_t id : instance)
    if (id > 0) ++pixels[id];
  std::set<std::string> categories;
  int32_t furniture = 0;
  for (const auto& [id, n] : pixels) {
    const std::string& category = scene.instances[static_cast<size_t>(id - 1)].category;
    const bool structure = category == "wall" || category == "floor" || category == "ceiling";
    if (structure || n * 500 < static_cast<int32_t>(instance.size())) continue;
    ++furniture;
    if (!category.empty()) categories.insert(category);
  }
  return 1000 * static_cast<int32_t>(categories.size()) + furniture;
}

// A navigable pose on the largest island that faces the most furnished side: 64 random points
// (fixed seed, so the same house always gives the same picture), 12 headings each, judged on
// small renders.
Pose chooseFurnishedPose(const Scene& scene, const NavMesh& navmesh, const RenderScene& render) {
  NavQuery query(navmesh);
  Rng rng(rngPurpose("cow render pose"));
  Camera probe;
  probe.width = probe.height = 48;
  Pose best{};
  int32_t best_seen = -1;
  for (int32_t i = 0; i < 64; ++i) {
    const std::optional<Vec3f> point =
        query.randomPoint([&] { return rng.uniformFloat(); }, navmesh.largestIsland());
    if (!point) break;
    for (int32_t k = 0; k < 12; ++k) {
      const Pose pose{*point, degToRad(30.0f * static_cast<float>(k))};
      const int32_t seen = furnishedScore(scene, renderAt(probe, render, pose).instance);
      if (seen > best_seen) {
        best_seen = seen;
        best = pose;
      }
    }
  }
  if (best_seen < 0) throw Error(scene.name, "the house has no navigable place to stand");
  return best;
}

void writePng(const std::filesystem::path& path, const cv::Mat& bgr) {
  if (!cv::imwrite(path.string(), bgr)) throw Error(path.string(), "cannot write the image");
  std::printf("wrote %s\n", path.string().c_str());
}

// A distinct, stable colour per instance id (golden-angle hue steps); 0 (nothing hit) is black.
cv::Vec3b instanceColour(int32_t id) {
  if (id <= 0) return {0, 0, 0};
  const float hue = std::fmod(static_cast<float>(id) * 137.50776f, 360.0f);
  const float sat = 0.55f + 0.45f * static_cast<float>((id * 7) % 3) / 2.0f;
  const float val = 0.65f + 0.35f * static_cast<float>((id * 11) % 4) / 3.0f;
  cv::Mat hsv(1, 1, CV_32FC3, cv::Scalar(hue, sat, val)), bgr;
  cv::cvtColor(hsv, bgr, cv::COLOR_HSV2BGR);
  const cv::Vec3f c = bgr.at<cv::Vec3f>(0, 0);
  return {static_cast<uint8_t>(c[0] * 255), static_cast<uint8_t>(c[1] * 255),
          static_cast<uint8_t>(c[2] * 255)};
}

void writeImages(const Camera& camera, const Scene& scene, const Images& images,
                 const std::string& prefix) {
  const int w = camera.width, h = camera.height;

  cv::Mat rgb(h, w, CV_8UC3, const_cast<uint8_t*>(images.rgb.data())), bgr;
  cv::cvtColor(rgb, bgr, cv::COLOR_RGB2BGR);
  writePng(prefix + "_rgb.png", bgr);

  // Depth: 0 m .. the farthest hit, turbo colour map; misses black.
  float far = 0;
  for (float d : images.depth) far = std::max(far, d);
  cv::Mat depth8(h, w, CV_8UC1);
  for (int i = 0; i < w * h; ++i)
    depth8.data[i] =
        far > 0 ? static_cast<uint8_t>(std::lround(255.0f * images.depth[i] / far)) : 0;
  cv::Mat depth_colour;
  cv::applyColorMap(depth8, depth_colour, cv::COLORMAP_TURBO);
  for (int i = 0; i < w * h; ++i)
    if (images.depth[i] <= 0) depth_colour.at<cv::Vec3b>(i / w, i % w) = {0, 0, 0};
  writePng(prefix + "_depth.png", depth_colour);
  std::printf("depth range 0 .. %.2f m\n", far);

  cv::Mat ids(h, w, CV_8UC3);
  std::map<int32_t, int32_t> pixels;
  for (int i = 0; i < w * h; ++i) {
    ids.at<cv::Vec3b>(i / w, i % w) = instanceColour(images.instance[i]);
    if (images.instance[i] > 0) ++pixels[images.instance[i]];
  }
  writePng(prefix + "_instance.png", ids);

  std::printf("%8s %7s  %-18s %s\n", "instance", "pixels", "category", "name");
  for (const auto& [id, n] : pixels) {
    const Instance& inst = scene.instances[static_cast<size_t>(id - 1)];
    std::printf("%8d %6.2f%%  %-18s %s\n", id, 100.0 * n / (w * h),
                inst.category.empty() ? "-" : inst.category.c_str(), inst.name.c_str());
  }
}

void run(const RenderOptions& options) {
  prepareOutputFile(options.out + "_rgb.png", "--out");
  const Catalog catalog = openCatalog(options.catalog);
  const Scene scene = loadHouseScene(options.house, catalog);
  Camera camera;
  camera.width = options.width;
  camera.height = options.height;
  camera.hfov_rad = degToRad(options.hfov_deg);
  checkCamera(camera);
  std::optional<Pose> given;
  if (!options.pose.empty()) given = parsePose(options.pose, scene);
  const RenderScene render(scene);
  const NavMesh navmesh = NavMesh::build(scene);
  NavQuery query(navmesh);
  Pose pose = given ? *given : chooseFurnishedPose(scene, navmesh, render);
  if (given) {
    // The floor height comes from the navmesh so that the camera height is above the floor.
    const std::optional<Vec3f> snapped = query.snap(pose.position);
    if (snapped) pose.position.y = snapped->y;
  }
  std::printf("pose %.3f,%.3f,%.1f (x, z metres, yaw degrees)%s\n", pose.position.x,
              pose.position.z, radToDeg(pose.yaw),
              query.isNavigable(pose.position) ? "" : " (not navigable)");
  writeImages(camera, scene, renderAt(camera, render, pose), options.out);
}

}  // namespace

void registerRenderCommand(CLI::App& app) {
  auto options = std::make_shared<RenderOptions>();
  CLI::App* cmd = app.add_subcommand("render", "Render what an agent sees in a house");
  cmd->add_option("house", options->house, "House spec (.json) or GLB scene (.glb)")->required();
  cmd->add_option("--pose", options->pose,
                  "x,z,yaw_deg of the agent; default: a navigable pose facing the most furniture");
  cmd->add_option("--out", options->out, "Output prefix: PREFIX_rgb.png, _depth.png, _instance.png")
      ->required();
  cmd->add_option("--width", options->width, "Image width in pixels")->capture_default_str();
  cmd->add_option("--height", options->height, "Image height in pixels")->capture_default_str();
  cmd->add_option("--hfov", options->hfov_deg, "Horizontal field of view, degrees")
      ->capture_default_str();
  addCatalogOptions(*cmd, options->catalog);
  cmd->callback([options] { run(*options); });
}

}  // namespace cow::tools
