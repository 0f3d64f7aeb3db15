// cow render-map HOUSE --out PNG [--episodes FILE --episode ID] [--scale PX_PER_M]: the
// ground-truth top-down map of a house (rooms, walls, doors, furniture footprints, benchmark
// objects, the navmesh) and optionally one episode's start, goals and shortest path.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "components/pose.hpp"
#include "engine/error.hpp"
#include "run/houses.hpp"
#include "scenes/episodes.hpp"
#include "scenes/house.hpp"
#include "scenes/navmesh.hpp"
#include "scenes/scene_builder.hpp"
#include "tools/commands.hpp"
#include "tools/common.hpp"

namespace cow::tools {
namespace {

struct RenderMapOptions {
  std::string house;
  std::string out;
  std::string episodes;
  std::string episode;
  float scale = 60.0f;  // pixels per metre
  CatalogOptions catalog;
};

constexpr float kMargin = 0.5f;  // metres of blank paper around the house
const cv::Scalar kPaper{250, 250, 250};
const cv::Scalar kWall{45, 45, 45};
const cv::Scalar kDoor{40, 120, 190};  // BGR: brown
const cv::Scalar kFurniture{110, 110, 110};
const cv::Scalar kText{30, 30, 30};
const cv::Scalar kNavmesh{215, 130, 30};  // BGR: blue, blended over the floor
constexpr double kNavmeshAlpha = 0.35;
const cv::Scalar kPath{0, 130, 255};   // BGR: orange
const cv::Scalar kStart{40, 170, 40};  // BGR: green
const cv::Scalar kGoal{0, 0, 235};     // BGR: red, on a white halo to stand out of any fill
const cv::Scalar kViewPoint{0, 0, 235};

// World (x, z) to pixels: +X right, +Z down, origin at the top-left corner of the map.
struct MapFrame {
  float x0 = 0, z0 = 0, scale = 1;
  cv::Point2f toImage(float x, float z) const { return {(x - x0) * scale, (z - z0) * scale}; }
  cv::Point pixel(float x, float z) const {
    const cv::Point2f p = toImage(x, z);
    return {static_cast<int>(std::floor(p.x)), static_cast<int>(std::floor(p.y))};
  }
};

cv::Scalar roomColour(const std::string& type) {
  static const std::map<std::string, cv::Scalar> colours = {
      {"living", {205, 235, 250}},   {"kitchen", {210, 245, 220}}, {"bedroom", {235, 220, 245}},
      {"bathroom", {240, 245, 215}}, {"office", {215, 240, 240}},  {"hallway", {228, 228, 228}},
      {"dining", {215, 225, 250}}};
  const auto it = colours.find(type);
  return it != colours.end() ? it->second : cv::Scalar{225, 230, 235};
}

// A saturated, stable colour per category (golden-angle hue steps over the sorted list).
cv::Scalar categoryColour(int32_t index) {
  const float hue = std::fmod(static_cast<float>(index) * 137.50776f + 20.0f, 360.0f);
  const float val = index % 2 == 0 ? 0.85f : 0.65f;
  cv::Mat hsv(1, 1, CV_32FC3, cv::Scalar(hue, 0.8f, val)), bgr;
  cv::cvtColor(hsv, bgr, cv::COLOR_HSV2BGR);
  const cv::Vec3f c = bgr.at<cv::Vec3f>(0, 0);
  return {std::round(c[0] * 255), std::round(c[1] * 255), std::round(c[2] * 255)};
}

bool isBenchmarkCategory(const std::string& category) {
  return !category.empty() && category != "wall" && category != "floor" && category != "ceiling" &&
         category != "door";
}

std::string hex(const cv::Scalar& bgr) {
  char text[8];
  std::snprintf(text, sizeof text, "#%02x%02x%02x", static_cast<int>(bgr[2]),
                static_cast<int>(bgr[1]), static_cast<int>(bgr[0]));
  return text;
}

std::vector<cv::Point> toPixels(const MapFrame& frame, const std::vector<Vec2f>& polygon) {
  std::vector<cv::Point> points;
  for (const Vec2f& p : polygon) points.push_back(frame.pixel(p.x, p.y));
  return points;
}

void drawFootprint(cv::Mat& image, const MapFrame& frame, const Aabb& box, const cv::Scalar& colour,
                   int thickness) {
  cv::rectangle(image, frame.pixel(box.lo.x, box.lo.z), frame.pixel(box.hi.x, box.hi.z), colour,
                thickness, cv::LINE_8);
}

// Text centred at `centre` on a translucent white box, so it reads over any fill.
void drawLabel(cv::Mat& image, const std::string& text, cv::Point centre, double font_scale) {
  int baseline = 0;
  const cv::Size size = cv::getTextSize(text, cv::FONT_HERSHEY_SIMPLEX, font_scale, 1, &baseline);
  const cv::Point origin{centre.x - size.width / 2, centre.y + size.height / 2};
  const cv::Rect box(origin.x - 3, origin.y - size.height - 3, size.width + 6,
                     size.height + baseline + 5);
  const cv::Rect clipped = box & cv::Rect(0, 0, image.cols, image.rows);
  if (clipped.area() > 0) {
    cv::Mat roi = image(clipped);
    cv::Mat white(roi.size(), roi.type(), cv::Scalar(255, 255, 255));
    cv::addWeighted(roi, 0.35, white, 0.65, 0, roi);
  }
  cv::putText(image, text, origin, cv::FONT_HERSHEY_SIMPLEX, font_scale, kText, 1, cv::LINE_AA);
}

cv::Point polygonCentroid(const MapFrame& frame, const std::vector<Vec2f>& polygon) {
  double area = 0, cx = 0, cz = 0;
  for (size_t i = 0; i < polygon.size(); ++i) {
    const Vec2f& a = polygon[i];
    const Vec2f& b = polygon[(i + 1) % polygon.size()];
    const double cross = static_cast<double>(a.x) * b.y - static_cast<double>(b.x) * a.y;
    area += cross;
    cx += (a.x + b.x) * cross;
    cz += (a.y + b.y) * cross;
  }
  if (std::abs(area) < 1e-9) return frame.pixel(polygon[0].x, polygon[0].y);
  return frame.pixel(static_cast<float>(cx / (3 * area)), static_cast<float>(cz / (3 * area)));
}

// Walls as filled strips with the door openings left out; each opening gets a thin door line.
void drawWalls(cv::Mat& image, const MapFrame& frame, const HouseSpec& spec) {
  for (const HouseWall& wall : spec.walls) {
    const float dx = wall.b.x - wall.a.x, dz = wall.b.y - wall.a.y;
    const float length = std::sqrt(dx * dx + dz * dz);
    if (length <= 0) continue;
    const Vec2f u{dx / length, dz / length};
    const Vec2f n{-u.y * wall.thickness / 2, u.x * wall.thickness / 2};
    const auto at = [&](float s) { return Vec2f{wall.a.x + u.x * s, wall.a.y + u.y * s}; };
    const auto strip = [&](float s0, float s1, const cv::Scalar& colour) {
      const Vec2f p = at(s0), q = at(s1);
      const std::vector<Vec2f> quad = {{p.x + n.x, p.y + n.y},
                                       {q.x + n.x, q.y + n.y},
                                       {q.x - n.x, q.y - n.y},
                                       {p.x - n.x, p.y - n.y}};
      cv::fillConvexPoly(image, toPixels(frame, quad), colour, cv::LINE_8);
    };
    float s = 0;
    for (const HouseDoor& door : wall.doors) {
      const float d0 = door.offset - door.width / 2, d1 = door.offset + door.width / 2;
      if (d0 > s) strip(s, d0, kWall);
      const Vec2f p = at(d0), q = at(d1);
      cv::line(image, frame.pixel(p.x, p.y), frame.pixel(q.x, q.y), kDoor,
               std::max(3, static_cast<int>(frame.scale * 0.05f)), cv::LINE_AA);
      s = std::max(s, d1);
    }
    if (s < length) strip(s, length, kWall);
  }
}

// A 1 m bar (or longer at small scales) and the axes note, with its left end at `left`.
void drawScaleBar(cv::Mat& image, const MapFrame& frame, cv::Point left) {
  float metres = 1;
  while (metres * frame.scale < 50) metres *= 2;
  const int length = static_cast<int>(std::lround(metres * frame.scale));
  cv::line(image, left, left + cv::Point(length, 0), kText, 3, cv::LINE_8);
  cv::line(image, left + cv::Point(0, -5), left + cv::Point(0, 5), kText, 2);
  cv::line(image, left + cv::Point(length, -5), left + cv::Point(length, 5), kText, 2);
  char text[32];
  std::snprintf(text, sizeof text, "%g m", static_cast<double>(metres));
  cv::putText(image, text, left + cv::Point(length + 6, 5), cv::FONT_HERSHEY_SIMPLEX, 0.45, kText,
              1, cv::LINE_AA);
  // Axes as the repo's top-down grids have them: +X right, +Z down (-Z, the yaw-0 heading, up).
  cv::putText(image, "+X right, +Z down", left + cv::Point(length + 50, 5),
              cv::FONT_HERSHEY_SIMPLEX, 0.45, kText, 1, cv::LINE_AA);
}

struct LegendEntry {
  cv::Scalar colour;
  std::string text;
  bool outline = false;  // drawn as an outlined box rather than a swatch
};

// The scale bar, then legend rows wrapped to the map's width: the strip below the map (on the
// map itself the bar would cover the house at small scales).
cv::Mat legendStrip(const std::vector<LegendEntry>& entries, const MapFrame& frame, int width) {
  constexpr int kRow = 20, kSwatch = 12, kPad = 8;
  std::vector<std::pair<cv::Point, const LegendEntry*>> placed;
  int x = kPad, y = kPad + kRow;
  for (const LegendEntry& entry : entries) {
    int baseline = 0;
    const int w = kSwatch + 5 +
                  cv::getTextSize(entry.text, cv::FONT_HERSHEY_SIMPLEX, 0.42, 1, &baseline).width +
                  14;
    if (x + w > width - kPad && x > kPad) {
      x = kPad;
      y += kRow;
    }
    placed.push_back({{x, y}, &entry});
    x += w;
  }
  cv::Mat strip(y + kRow + kPad / 2, width, CV_8UC3, kPaper);
  cv::line(strip, {0, 0}, {width, 0}, {200, 200, 200}, 1);
  drawScaleBar(strip, frame, {kPad, kPad + 8});
  for (const auto& [at, entry] : placed) {
    const cv::Rect swatch(at.x, at.y + 2, kSwatch, kSwatch);
    if (entry->outline) {
      cv::rectangle(strip, swatch, entry->colour, 2);
    } else {
      cv::rectangle(strip, swatch, entry->colour, cv::FILLED);
      cv::rectangle(strip, swatch, {80, 80, 80}, 1);
    }
    cv::putText(strip, entry->text, {at.x + kSwatch + 5, at.y + 12}, cv::FONT_HERSHEY_SIMPLEX, 0.42,
                kText, 1, cv::LINE_AA);
  }
  return strip;
}

struct EpisodeView {
  ObjectNavEpisode episode;
  std::vector<ObjectGoal> goals;
};

std::optional<EpisodeView> findEpisode(const RenderMapOptions& options,
                                       const std::string& house_stem) {
  if (options.episodes.empty() && options.episode.empty()) return std::nullopt;
  if (options.episodes.empty()) throw Error("--episode", "needs --episodes FILE");
  if (options.episode.empty()) throw Error("--episodes", "needs --episode ID");
  if (!std::filesystem::exists(options.episodes))
    throw Error(options.episodes, "no such episodes file");
  ObjectNavDataset dataset = readObjectNavDataset(options.episodes);
  const auto in_house = [&](const ObjectNavEpisode& e) {
    return std::filesystem::path(e.scene_id).stem().string() == house_stem;
  };
  if (std::none_of(dataset.episodes.begin(), dataset.episodes.end(), in_house))
    throw Error(options.episodes, "has no episode in house '" + house_stem + "'");
  for (const ObjectNavEpisode& e : dataset.episodes) {
    if (e.episode_id != options.episode) continue;
    if (!in_house(e))
      throw Error("--episode", "episode " + options.episode + " is in house '" + e.scene_id +
                                   "', not '" + house_stem + "'");
    EpisodeView view{e, {}};
    const auto goals = dataset.goals_by_category.find(goalsKey(e.scene_id, e.object_category));
    if (goals != dataset.goals_by_category.end()) view.goals = goals->second;
    return view;
  }
  throw Error("--episode", "no episode '" + options.episode + "' in " + options.episodes);
}

void run(const RenderMapOptions& options) {
  prepareOutputFile(options.out, "--out");
  if (!(options.scale >= 5 && options.scale <= 400))
    throw Error("--scale", "expected 5 .. 400 pixels per metre");
  if (!std::filesystem::exists(options.house)) throw Error(options.house, "no such house file");
  const HouseSpec spec = readHouse(options.house);
  const std::string stem = std::filesystem::path(options.house).stem().string();
  const std::optional<EpisodeView> episode = findEpisode(options, stem);
  const Catalog catalog = openCatalog(options.catalog);
  const Scene scene = buildScene(spec, catalog);
  const NavMesh navmesh = NavMesh::build(scene);

  const MapFrame frame{scene.bounds.lo.x - kMargin, scene.bounds.lo.z - kMargin, options.scale};
  const int width = static_cast<int>(
      std::ceil((scene.bounds.hi.x - scene.bounds.lo.x + 2 * kMargin) * options.scale));
  const int height = static_cast<int>(
      std::ceil((scene.bounds.hi.z - scene.bounds.lo.z + 2 * kMargin) * options.scale));
  cv::Mat map(height, width, CV_8UC3, kPaper);

  for (const Room& room : scene.rooms)
    cv::fillPoly(map, std::vector<std::vector<cv::Point>>{toPixels(frame, room.polygon)},
                 roomColour(room.type), cv::LINE_8);

  // The walkable area, translucent so the room colours stay readable beneath it.
  cv::Mat walkable(map.size(), CV_8UC1, cv::Scalar(0));
  std::vector<std::vector<cv::Point>> polygons;
  for (const std::vector<Vec2f>& outline : navmesh.polygonOutlines())
    polygons.push_back(toPixels(frame, outline));
  for (const auto& polygon : polygons) cv::fillConvexPoly(walkable, polygon, 255, cv::LINE_8);
  cv::Mat tinted;
  cv::addWeighted(map, 1 - kNavmeshAlpha, cv::Mat(map.size(), map.type(), kNavmesh), kNavmeshAlpha,
                  0, tinted);
  tinted.copyTo(map, walkable);
  std::vector<std::vector<cv::Point>> contours;
  cv::findContours(walkable, contours, cv::RETR_LIST, cv::CHAIN_APPROX_SIMPLE);
  cv::drawContours(map, contours, -1, kNavmesh, 1, cv::LINE_8);

  // Furniture outlines, then benchmark objects filled, larger first so small ones stay on top.
  std::vector<std::string> categories;
  std::vector<const Instance*> objects;
  for (const Instance& inst : scene.instances) {
    if (inst.bounds.empty() || !isBenchmarkCategory(inst.category)) continue;
    objects.push_back(&inst);
    categories.push_back(inst.category);
  }
  std::sort(categories.begin(), categories.end());
  categories.erase(std::unique(categories.begin(), categories.end()), categories.end());
  const auto colourOf = [&](const std::string& category) {
    return categoryColour(static_cast<int32_t>(
        std::lower_bound(categories.begin(), categories.end(), category) - categories.begin()));
  };
  for (const Instance& inst : scene.instances)
    if (!inst.bounds.empty() && inst.category.empty())
      drawFootprint(map, frame, inst.bounds, kFurniture, 1);
  const auto footprint = [](const Instance* i) {
    return (i->bounds.hi.x - i->bounds.lo.x) * (i->bounds.hi.z - i->bounds.lo.z);
  };
  std::stable_sort(objects.begin(), objects.end(), [&](const Instance* a, const Instance* b) {
    return footprint(a) > footprint(b);
  });
  for (const Instance* inst : objects) {
    drawFootprint(map, frame, inst->bounds, colourOf(inst->category), cv::FILLED);
    drawFootprint(map, frame, inst->bounds, {60, 60, 60}, 1);
  }

  drawWalls(map, frame, spec);

  for (const Room& room : scene.rooms)
    if (!room.polygon.empty())
      drawLabel(map, room.type, polygonCentroid(frame, room.polygon),
                std::clamp(options.scale / 120.0, 0.35, 0.7));

  if (episode) {
    const ObjectNavEpisode& e = episode->episode;
    NavQuery query(navmesh);
    // The shortest path to the nearest view point of any goal.
    std::vector<Vec3f> best_path;
    float best = kUnreachable;
    for (const ObjectGoal& goal : episode->goals)
      for (const Vec3f& view : goal.view_points) {
        std::vector<Vec3f> path;
        const float d = query.geodesicDistance(e.start_position, view, &path);
        if (d < best) {
          best = d;
          best_path = path;
        }
      }
    for (const ObjectGoal& goal : episode->goals)
      for (const Vec3f& view : goal.view_points)
        cv::circle(map, frame.pixel(view.x, view.z),
                   std::max(1, static_cast<int>(frame.scale / 40)), kViewPoint, cv::FILLED,
                   cv::LINE_8);
    for (const ObjectGoal& goal : episode->goals) {
      if (goal.object_id < 1 || goal.object_id > static_cast<int32_t>(scene.instances.size()))
        continue;
      const Aabb& box = scene.instances[static_cast<size_t>(goal.object_id - 1)].bounds;
      const cv::Point lo = frame.pixel(box.lo.x, box.lo.z), hi = frame.pixel(box.hi.x, box.hi.z);
      cv::rectangle(map, lo - cv::Point(4, 4), hi + cv::Point(4, 4), {255, 255, 255}, 5,
                    cv::LINE_8);
      cv::rectangle(map, lo - cv::Point(4, 4), hi + cv::Point(4, 4), kGoal, 2, cv::LINE_8);
    }
    for (size_t i = 1; i < best_path.size(); ++i)
      cv::line(map, frame.pixel(best_path[i - 1].x, best_path[i - 1].z),
               frame.pixel(best_path[i].x, best_path[i].z), kPath,
               std::max(2, static_cast<int>(frame.scale / 20)), cv::LINE_8);
    const cv::Point start = frame.pixel(e.start_position.x, e.start_position.z);
    const Vec3f forward = forwardOf(e.start_yaw);
    const float arrow = 0.6f * frame.scale;
    cv::arrowedLine(
        map, start,
        start + cv::Point(static_cast<int>(forward.x * arrow), static_cast<int>(forward.z * arrow)),
        kStart, 2, cv::LINE_AA, 0, 0.35);
    cv::circle(map, start, std::max(4, static_cast<int>(frame.scale / 10)), kStart, cv::FILLED,
               cv::LINE_AA);
    std::printf("episode %s: find %s, start pixel %d,%d, path %.2f m (%zu corners)\n",
                e.episode_id.c_str(), e.object_category.c_str(), start.x, start.y,
                static_cast<double>(best), best_path.size());
    for (const ObjectGoal& goal : episode->goals) {
      const cv::Point c = frame.pixel(goal.position.x, goal.position.z);
      std::printf("goal %d %s centre pixel %d,%d colour %s\n", goal.object_id,
                  goal.object_category.c_str(), c.x, c.y,
                  hex(colourOf(goal.object_category)).c_str());
    }
  }

  std::vector<LegendEntry> legend = {
      {kNavmesh, "navigable"}, {kWall, "wall"}, {kDoor, "door"}, {kFurniture, "furniture", true}};
  if (episode)
    for (const LegendEntry& entry :
         {LegendEntry{kStart, "start"}, LegendEntry{kPath, "shortest path"},
          LegendEntry{kGoal, "goal (" + episode->episode.object_category + ")", true}})
      legend.push_back(entry);
  for (const std::string& category : categories) legend.push_back({colourOf(category), category});
  cv::Mat image;
  cv::vconcat(map, legendStrip(legend, frame, width), image);

  const std::filesystem::path out(options.out);
  if (!cv::imwrite(out.string(), image)) throw Error(out.string(), "cannot write the image");
  std::printf("wrote %s (%dx%d, map %dx%d px at %g px/m, origin x %.3f z %.3f)\n",
              out.string().c_str(), image.cols, image.rows, width, height,
              static_cast<double>(options.scale), static_cast<double>(frame.x0),
              static_cast<double>(frame.z0));
}

}  // namespace

void registerRenderMapCommand(CLI::App& app) {
  auto options = std::make_shared<RenderMapOptions>();
  CLI::App* cmd =
      app.add_subcommand("render-map", "Draw the ground-truth top-down map of a house as a PNG");
  cmd->add_option("house", options->house, "House spec (.json) written by `cow scenes gen`")
      ->required();
  cmd->add_option("--out", options->out, "Output PNG")->required();
  cmd->add_option("--episodes", options->episodes, "ObjectNav dataset (.json.gz) to draw from");
  cmd->add_option("--episode", options->episode, "Episode id: its start, goals and shortest path");
  cmd->add_option("--scale", options->scale, "Pixels per metre")->capture_default_str();
  addCatalogOptions(*cmd, options->catalog);
  cmd->callback([options] { run(*options); });
}

}  // namespace cow::tools
