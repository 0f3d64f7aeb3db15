#include "io/video.hpp"

#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdio>
#include <deque>
#include <exception>
#include <mutex>
#include <optional>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "components/action.hpp"
#include "components/episode.hpp"
#include "components/explore.hpp"
#include "components/map.hpp"
#include "components/observation.hpp"
#include "components/odometry.hpp"
#include "components/pose.hpp"
#include "components/saliency.hpp"
#include "engine/error.hpp"
#include "engine/threads.hpp"
#include "video/mp4_writer.hpp"

namespace cow {

namespace {

constexpr int32_t kCaptionPx = 44;
constexpr double kSaliencyAlpha = 0.55;
// BGR colours of the map.
const cv::Vec3b kUnknownColour{48, 48, 48};
const cv::Vec3b kFreeColour{205, 205, 205};
const cv::Vec3b kOccupiedColour{110, 60, 25};
const cv::Vec3b kFrontierColour{230, 200, 0};
const cv::Scalar kPathColour{40, 170, 40};
const cv::Scalar kEstimatedColour{0, 140, 255};
const cv::Scalar kTrueColour{255, 0, 255};
const cv::Scalar kGoalColour{0, 230, 255};
const cv::Scalar kFiredColour{0, 255, 255};

const char* actionName(int32_t action) {
  switch (static_cast<Action>(action)) {
    case Action::kStop:
      return "STOP";
    case Action::kMoveForward:
      return "MOVE_FORWARD";
    case Action::kTurnLeft:
      return "TURN_LEFT";
    case Action::kTurnRight:
      return "TURN_RIGHT";
  }
  return "?";
}

const char* modeName(int32_t mode) {
  switch (static_cast<FbeMode>(mode)) {
    case FbeMode::kSpin:
      return "spin";
    case FbeMode::kExplore:
      return "explore";
    case FbeMode::kExploit:
      return "exploit";
  }
  return "?";
}

int32_t evenAtLeast2(double v) { return std::max(2, static_cast<int32_t>(std::lround(v / 2)) * 2); }

void putLine(cv::Mat& frame, const std::string& text, int32_t y, const cv::Scalar& colour) {
  cv::putText(frame, text, {8, y}, cv::FONT_HERSHEY_SIMPLEX, 0.5, colour, 1, cv::LINE_AA);
}

// OpenCV's colour map as a table of 256 BGR entries, made once: one lookup a pixel.
struct ColourTable {
  cv::Vec3b colour[256];
  explicit ColourTable(cv::ColormapTypes map) {
    cv::Mat ramp(1, 256, CV_8UC1), mapped;
    for (int i = 0; i < 256; ++i) ramp.data[i] = static_cast<uint8_t>(i);
    cv::applyColorMap(ramp, mapped, map);
    for (int i = 0; i < 256; ++i) colour[i] = mapped.at<cv::Vec3b>(0, i);
  }
};
const ColourTable& jetTable() {
  static const ColourTable table(cv::COLORMAP_JET);
  return table;
}
const ColourTable& turboTable() {
  static const ColourTable table(cv::COLORMAP_TURBO);
  return table;
}

// A panel showing a camera-sized picture is drawn in place when it is camera-sized (the
// default); otherwise in `work`, and finishPicture() resizes that into the panel.
cv::Mat pictureCanvas(cv::Mat panel, cv::Mat& work, const Camera& camera) {
  if (panel.cols == camera.width && panel.rows == camera.height) return panel;
  work.create(camera.height, camera.width, CV_8UC3);
  return work;
}
void finishPicture(const cv::Mat& canvas, cv::Mat panel, int interpolation) {
  if (canvas.data != panel.data) cv::resize(canvas, panel, panel.size(), 0, 0, interpolation);
}

}  // namespace

std::filesystem::path episodeVideoPath(const VideoConfig& config, int64_t index) {
  return config.dir / ("episode_" + std::to_string(index) + ".mp4");
}

int64_t episodeVideoFrames(const VideoConfig& config, int64_t steps) {
  return steps + config.outcome_frames;
}

EpisodeVideoRecorder::Timing& EpisodeVideoRecorder::Timing::operator+=(const Timing& other) {
  frames += other.frames, compose_s += other.compose_s, encode_s += other.encode_s;
  snapshot_s += other.snapshot_s, wait_s += other.wait_s;
  return *this;
}

struct EpisodeVideoRecorder::SlotVideo {
  // Written as <final>.part and renamed when complete, so that no run that ends early (a
  // signal, kill -9, a full disk) leaves a video that cannot be played under the final name.
  std::filesystem::path final_path;
  std::unique_ptr<Mp4Writer> writer;
  Camera camera;
  MapGrid grid;
  std::vector<Vec2f> goals;  // the episode's goal instances, world (x, z)
  cv::Mat caption_template;  // the caption strip without its first line (the episode, the legend)
  int32_t steps = 0;         // frames queued so far (the tick's count)
  int64_t pending = 0;       // its jobs queued or running (under Background::mutex)
  bool busy = false;         // a thread is writing one of its jobs (under Background::mutex)
  // Touched only by the thread writing one of its jobs (busy), one at a time:
  bool failed = false;                      // a job raised, so the rest are skipped
  cv::Mat frame;                            // the last frame written, reused for the outcome
  std::string caption;                      // the first caption line of the last frame
  cv::Mat image, depth, cells, fired_mask;  // work images, reused every frame
};

// What one frame shows, copied from the table on the tick: the background composes from this
// alone, while the tick goes on changing the columns.
struct EpisodeVideoRecorder::Snapshot {
  std::vector<uint8_t> rgb;
  std::vector<float> saliency, depth, map_saliency;
  std::vector<uint8_t> occupancy;
  std::vector<int32_t> path;  // the A* path's cells
  Vec2f origin;
  Pose true_pose, estimated;
  int32_t fired = 0, action = 0, mode = 0, action_success = 0;
  int32_t step = 0;  // from 1
};

// A frame (snapshot) or the end of the video (outcome) of one video.
struct EpisodeVideoRecorder::Job {
  std::shared_ptr<SlotVideo> video;
  std::unique_ptr<Snapshot> snapshot;
  std::optional<EpisodeResult> outcome;
};

struct EpisodeVideoRecorder::Background {
  std::mutex mutex;
  std::condition_variable done;  // for the tick: jobs done, their snapshots free again
  std::deque<Job> jobs;
  std::vector<std::unique_ptr<Snapshot>> free;  // snapshots to reuse
  int32_t snapshots = 0;                        // made so far, at most queue_frames
  std::exception_ptr error;                     // the first a job raised, not yet reported
  bool draining = false;                        // a background task is writing queued jobs
  Timing timing;
  std::atomic<int64_t> written{0};
  // The pool's threads (every one but the tick's) take this arena's tasks when the tick's
  // systems leave them idle, a frame at a time: an extra thread would only take cores from the
  // systems. None with one thread: then the tick writes the frames when it waits.
  std::optional<tbb::task_arena> arena;
  // Under `mutex`: raises the error a job raised, once.
  void raiseError() {
    if (error) std::rethrow_exception(std::exchange(error, nullptr));
  }
};

namespace {

struct FrameLayout {
  int32_t image_w = 0;  // the RGB and depth panels' width (the camera's aspect)
  int32_t panel = 0;    // the panels' height and the map's side
  cv::Rect rgb() const { return {0, 0, image_w, panel}; }
  cv::Rect depth() const { return {image_w, 0, image_w, panel}; }
  cv::Rect map() const { return {2 * image_w, 0, panel, panel}; }
  cv::Rect caption() const { return {0, panel, 2 * image_w + panel, kCaptionPx}; }
  cv::Size size() const { return {2 * image_w + panel, panel + kCaptionPx}; }
};

FrameLayout frameLayout(const VideoConfig& config, const Camera& camera) {
  FrameLayout layout;
  layout.panel = evenAtLeast2(config.panel_px);
  layout.image_w =
      evenAtLeast2(static_cast<double>(layout.panel) * camera.width / std::max(1, camera.height));
  return layout;
}

// The caption strip's fixed part: the episode and its goal on the second line, and under the
// map the legend of its colours.
cv::Mat captionTemplate(const FrameLayout& layout, const std::string& episode_id,
                        const std::string& category) {
  cv::Mat strip(kCaptionPx, layout.size().width, CV_8UC3, cv::Scalar(0, 0, 0));
  char line[160];
  std::snprintf(line, sizeof line, "episode %s   goal: %s", episode_id.c_str(), category.c_str());
  putLine(strip, line, 38, {180, 180, 180});
  int x = layout.map().x + 4;
  const int y = 38;
  for (const auto& [label, colour] :
       {std::pair<const char*, cv::Scalar>{"est.", kEstimatedColour},
        {"true", kTrueColour},
        {"goal", kGoalColour},
        {"path", kPathColour},
        {"frontier", cv::Scalar(kFrontierColour[0], kFrontierColour[1], kFrontierColour[2])}}) {
    cv::rectangle(strip, {x, y - 9}, {x + 9, y}, colour, -1);
    cv::putText(strip, label, {x + 12, y}, cv::FONT_HERSHEY_SIMPLEX, 0.34, {255, 255, 255}, 1,
                cv::LINE_AA);
    x += 16 + 6 * static_cast<int>(std::string(label).size());
  }
  return strip;
}

}  // namespace

EpisodeVideoRecorder::EpisodeVideoRecorder(VideoConfig config, std::set<int64_t> episodes,
                                           int32_t capacity)
    : config_(std::move(config)),
      episodes_(std::move(episodes)),
      background_(std::make_unique<Background>()) {
  config_.queue_frames = std::max(1, config_.queue_frames);
  slots_.resize(static_cast<size_t>(capacity));
  if (const int32_t threads = currentThreadLimit(); threads > 1)
    background_->arena.emplace(threads - 1, 0, tbb::task_arena::priority::low);
}

void EpisodeVideoRecorder::drop(SlotVideo& video) {
  const std::filesystem::path part = video.writer->path();
  video.writer.reset();
  std::error_code ec;
  std::filesystem::remove(part, ec);
}

EpisodeVideoRecorder::~EpisodeVideoRecorder() {
  Background& b = *background_;
  {
    std::unique_lock<std::mutex> lock(b.mutex);
    helpUntil(lock, [&] { return b.jobs.empty() && !b.draining; });  // the frames queued
  }
  // Videos of episodes still running are dropped with them (a resumed run records them anew).
  for (std::shared_ptr<SlotVideo>& v : slots_)
    if (v) drop(*v);
}

bool EpisodeVideoRecorder::begin(const NavigationWorld& world, int32_t slot) {
  std::shared_ptr<SlotVideo>& v = slots_[static_cast<size_t>(slot)];
  v.reset();
  const int64_t index = world.episodeIndex(slot);
  if (!episodes_.contains(index)) return false;
  const FrameLayout layout = frameLayout(config_, world.setup().camera);
  auto video = std::make_shared<SlotVideo>();
  video->camera = world.setup().camera;
  video->grid = world.setup().mapping.grid;
  for (const ObjectGoal& goal : world.episodeGoals(slot))
    video->goals.push_back({goal.position.x, goal.position.z});
  std::error_code ec;
  std::filesystem::create_directories(config_.dir, ec);
  if (ec) throw Error(config_.dir.string(), "cannot create the folder: " + ec.message());
  video->final_path = episodeVideoPath(config_, index);
  std::filesystem::path part = video->final_path;
  part += ".part";
  video->writer = std::make_unique<Mp4Writer>(part, layout.size().width, layout.size().height,
                                              config_.encoding);
  video->caption_template =
      captionTemplate(layout, world.episodeId(slot), world.episodeCategory(slot));
  v = std::move(video);
  return true;
}

namespace {

// The RGB frame with the saliency blended over it (JET) and the fired region outlined.
void imagePanel(const uint8_t* rgb_pixels, const float* saliency, bool localizer_fired,
                const Camera& camera, cv::Mat& image, cv::Mat& fired_mask, cv::Mat panel) {
  const int32_t w = camera.width, h = camera.height;
  const cv::Mat rgb(h, w, CV_8UC3, const_cast<uint8_t*>(rgb_pixels));
  cv::Mat canvas = pictureCanvas(panel, image, camera);
  cv::cvtColor(rgb, canvas, cv::COLOR_RGB2BGR);
  // Most frames have no saliency: one branch-free pass finds out.
  bool any = false;
  for (int32_t i = 0; i < w * h; ++i) any |= saliency[i] > 0;
  const bool fired = any && localizer_fired;
  if (any) {
    const cv::Vec3b* jet = jetTable().colour;
    if (fired) fired_mask.create(h, w, CV_8UC1);
    for (int32_t i = 0; i < w * h; ++i) {
      const float s = std::min(saliency[i], 1.0f);
      if (fired) fired_mask.data[i] = s > 0 ? 255 : 0;
      if (!(s > 0)) continue;
      uint8_t* p = canvas.ptr<uint8_t>(i / w) + 3 * (i % w);
      const cv::Vec3b& q = jet[static_cast<int>(255.0f * s + 0.5f)];
      for (int c = 0; c < 3; ++c)
        p[c] = static_cast<uint8_t>((1 - kSaliencyAlpha) * p[c] + kSaliencyAlpha * q[c] + 0.5);
    }
  }
  finishPicture(canvas, panel, cv::INTER_LINEAR);
  if (fired) {
    std::vector<std::vector<cv::Point>> contours;
    cv::findContours(fired_mask, contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_SIMPLE);
    const double sx = static_cast<double>(panel.cols) / w, sy = static_cast<double>(panel.rows) / h;
    for (auto& contour : contours)
      for (cv::Point& p : contour)
        p = {static_cast<int>(std::lround((p.x + 0.5) * sx)),
             static_cast<int>(std::lround((p.y + 0.5) * sy))};
    cv::polylines(panel, contours, true, kFiredColour, 2, cv::LINE_AA);
  }
}

// Depth with a fixed turbo scale (stable colours from frame to frame), black where nothing is hit.
void depthPanel(const float* depth, const Camera& camera, float max_depth, cv::Mat& image,
                cv::Mat panel) {
  const int32_t w = camera.width, h = camera.height;
  const cv::Vec3b* turbo = turboTable().colour;
  cv::Mat canvas = pictureCanvas(panel, image, camera);
  const float to_index = 255.0f / max_depth;
  for (int32_t y = 0; y < h; ++y) {
    const float* row = depth + static_cast<ptrdiff_t>(y) * w;
    cv::Vec3b* out = canvas.ptr<cv::Vec3b>(y);
    for (int32_t x = 0; x < w; ++x)
      out[x] = row[x] > 0 ? turbo[static_cast<int>(std::min(row[x] * to_index, 255.0f) + 0.5f)]
                          : cv::Vec3b{0, 0, 0};
  }
  finishPicture(canvas, panel, cv::INTER_NEAREST);
}

// The square of the map shown: the known cells, the goals and both poses with a margin, its
// side one of a few lengths (6, 8, 12, 16, 24 or 32 m; at 0.125 m cells and 224 pixels, 2.3 or
// more pixels a cell up to 12 m) so the zoom changes seldom.
struct MapWindow {
  int32_t row = 0, col = 0, size = 0;
};
MapWindow mapWindow(const MapGrid& grid, std::span<const uint8_t> occupancy, Vec2f origin,
                    std::span<const Vec2f> points) {
  const int32_t n = grid.size;
  const cv::Mat known(n, n, CV_8UC1, const_cast<uint8_t*>(occupancy.data()));
  const cv::Rect box = cv::boundingRect(known);  // of the non-zero (known) cells
  int32_t r0 = n, r1 = -1, c0 = n, c1 = -1;
  const auto include = [&](int32_t r, int32_t c) {
    r0 = std::min(r0, r), r1 = std::max(r1, r), c0 = std::min(c0, c), c1 = std::max(c1, c);
  };
  if (!box.empty()) {
    include(box.y, box.x);
    include(box.y + box.height - 1, box.x + box.width - 1);
  }
  for (const Vec2f& p : points) {
    const MapIndex i = worldToMapIndex(grid, origin, p.x, p.y);
    include(std::clamp(i.row, 0, n - 1), std::clamp(i.col, 0, n - 1));
  }
  const auto cells = [&](float metres) {
    return std::max(1, static_cast<int32_t>(std::lround(metres / grid.cell_m)));
  };
  const int32_t margin = cells(0.75f);
  const int32_t need = std::max(r1 - r0, c1 - c0) + 1 + 2 * margin;
  MapWindow w;
  for (const float metres : {6.0f, 8.0f, 12.0f, 16.0f, 24.0f, kMapExtentM}) {
    w.size = std::min(cells(metres), n);
    if (w.size >= need) break;
  }
  // Centred on the box, on a 1 m grid so the view does not creep cell by cell.
  const int32_t snap = cells(1.0f);
  const auto place = [&](int32_t lo, int32_t hi) {
    const int32_t start = ((lo + hi + 1) / 2 - w.size / 2 + snap / 2) / snap * snap;
    return std::clamp(start, 0, n - w.size);
  };
  w.row = place(r0, r1);
  w.col = place(c0, c1);
  return w;
}

// What the map panel shows: the slot's map and where it is, its path, its poses and the goals.
struct MapView {
  const MapGrid& grid;
  std::span<const uint8_t> occupancy;
  std::span<const float> saliency;
  Vec2f origin;
  std::span<const int32_t> path;  // the A* path's cells
  Pose true_pose, estimated;
  std::span<const Vec2f> goals;  // world (x, z)
};

// The map window: occupancy, frontier, saliency tint, path, goals and both poses.
void mapPanel(const MapView& map, cv::Mat& cells, cv::Mat panel) {
  const std::span<const uint8_t> occupancy = map.occupancy;
  const std::span<const float> saliency = map.saliency;
  const Vec2f origin = map.origin;
  const Pose& true_pose = map.true_pose;
  const Pose& estimated = map.estimated;
  const MapGrid& grid = map.grid;
  const int32_t n = grid.size;
  std::vector<Vec2f> points = {{true_pose.position.x, true_pose.position.z},
                               {estimated.position.x, estimated.position.z}};
  points.insert(points.end(), map.goals.begin(), map.goals.end());
  const MapWindow view = mapWindow(grid, occupancy, origin, points);
  const int32_t window = view.size;
  const auto at = [&](int32_t r, int32_t c) {
    return static_cast<MapCell>(occupancy[static_cast<size_t>(grid.index(c, r))]);
  };
  cells.create(window, window, CV_8UC3);
  for (int32_t wr = 0; wr < window; ++wr) {
    const int32_t r = view.row + wr;
    cv::Vec3b* out = cells.ptr<cv::Vec3b>(wr);
    for (int32_t wc = 0; wc < window; ++wc) {
      const int32_t c = view.col + wc;
      const MapCell cell = at(r, c);
      cv::Vec3b colour = kUnknownColour;
      if (cell == MapCell::kOccupied) {
        colour = kOccupiedColour;
      } else if (cell == MapCell::kFree) {
        // A frontier cell: free with an unknown 4-neighbour (the grid's border is not unknown).
        const bool frontier = (r > 0 && at(r - 1, c) == MapCell::kUnknown) ||
                              (r + 1 < n && at(r + 1, c) == MapCell::kUnknown) ||
                              (c > 0 && at(r, c - 1) == MapCell::kUnknown) ||
                              (c + 1 < n && at(r, c + 1) == MapCell::kUnknown);
        colour = frontier ? kFrontierColour : kFreeColour;
      }
      const float s = saliency[static_cast<size_t>(grid.index(c, r))];
      if (s > 0) {
        // Red, stronger with the value, so weak saliency still shows.
        const float a = 0.35f + 0.65f * std::min(s, 1.0f);
        colour = {static_cast<uint8_t>((1 - a) * colour[0]),
                  static_cast<uint8_t>((1 - a) * colour[1]),
                  static_cast<uint8_t>((1 - a) * colour[2] + a * 255)};
      }
      out[wc] = colour;
    }
  }
  cv::resize(cells, panel, panel.size(), 0, 0, cv::INTER_NEAREST);
  const double scale = static_cast<double>(panel.cols) / window;
  constexpr int kShift = 4;  // sub-pixel drawing
  const auto toPanel = [&](double col, double row) {
    return cv::Point(static_cast<int>(std::lround((col - view.col) * scale * (1 << kShift))),
                     static_cast<int>(std::lround((row - view.row) * scale * (1 << kShift))));
  };
  const auto worldToPanel = [&](float x, float z) {
    return toPanel((x - origin.x) / grid.cell_m, (z - origin.y) / grid.cell_m);
  };
  // The A* path, cell centres.
  if (map.path.size() > 1) {
    std::vector<cv::Point> points;
    points.reserve(map.path.size());
    for (const int32_t cell : map.path)
      points.push_back(toPanel(grid.col(cell) + 0.5, grid.row(cell) + 0.5));
    cv::polylines(panel, points, false, kPathColour, 2, cv::LINE_AA, kShift);
  }
  for (const Vec2f& goal : map.goals) {
    const cv::Point p = worldToPanel(goal.x, goal.y);
    cv::circle(panel, p, static_cast<int>(6 << kShift), {0, 0, 0}, -1, cv::LINE_AA, kShift);
    cv::circle(panel, p, static_cast<int>(4 << kShift), kGoalColour, -1, cv::LINE_AA, kShift);
  }
  const auto arrow = [&](const Pose& pose, const cv::Scalar& colour, int thickness) {
    const Vec3f f = forwardOf(pose.yaw);
    const cv::Point p = worldToPanel(pose.position.x, pose.position.z);
    const double len = 16.0 * (1 << kShift);
    const cv::Point tip(p.x + static_cast<int>(std::lround(f.x * len)),
                        p.y + static_cast<int>(std::lround(f.z * len)));
    cv::circle(panel, p, (thickness + 1) << kShift, colour, -1, cv::LINE_AA, kShift);
    cv::arrowedLine(panel, p, tip, colour, thickness, cv::LINE_AA, kShift, 0.4);
  };
  // The true pose wider and under the estimate, so it still shows around it where they agree.
  arrow(true_pose, kTrueColour, 4);
  arrow(estimated, kEstimatedColour, 2);
}

}  // namespace

void EpisodeVideoRecorder::record(const NavigationWorld& world) {
  const Table& table = world.table();
  const std::span<const int32_t> active = table.get(kActive);
  Background& b = *background_;
  for (int32_t slot = 0; slot < static_cast<int32_t>(slots_.size()); ++slot) {
    const std::shared_ptr<SlotVideo>& video = slots_[static_cast<size_t>(slot)];
    if (!video || active[static_cast<size_t>(slot)] == 0) continue;
    std::unique_ptr<Snapshot> snapshot;
    {
      std::unique_lock<std::mutex> lock(b.mutex);
      helpUntil(lock,
                [&] { return b.error || !b.free.empty() || b.snapshots < config_.queue_frames; });
      b.raiseError();
      if (b.free.empty()) {
        ++b.snapshots;
        snapshot = std::make_unique<Snapshot>();
      } else {
        snapshot = std::move(b.free.back());
        b.free.pop_back();
      }
    }
    const auto copying = std::chrono::steady_clock::now();
    const auto copy = [slot, &table]<typename T>(std::vector<T>& to, ColumnKey<T> key) {
      const std::span<const T> from = table.slot(key, slot);
      to.assign(from.begin(), from.end());
    };
    copy(snapshot->rgb, kRgb);
    copy(snapshot->saliency, kSaliency);
    copy(snapshot->depth, kDepth);
    copy(snapshot->occupancy, kMapOccupancy);
    copy(snapshot->map_saliency, kMapSaliency);
    const std::span<const int32_t> path = table.slot(kFbePath, slot);
    const auto length =
        static_cast<size_t>(std::clamp(table.get(kFbePathLength)[slot], 0, kFbePathCapacity));
    snapshot->path.assign(path.begin(), path.begin() + static_cast<ptrdiff_t>(length));
    snapshot->origin = table.get(kMapOrigin)[slot];
    snapshot->true_pose = table.get(kTruePose)[slot];
    snapshot->estimated = table.get(kEstimatedPose)[slot];
    snapshot->fired = table.get(kLocalizerFired)[slot];
    snapshot->action = table.get(kAction)[slot];
    snapshot->mode = table.get(kFbeMode)[slot];
    snapshot->action_success = table.get(kActionSuccess)[slot];
    snapshot->step = ++video->steps;
    const auto copied = std::chrono::steady_clock::now();
    const std::lock_guard<std::mutex> hold(b.mutex);
    b.timing.snapshot_s += std::chrono::duration<double>(copied - copying).count();
    queue({video, std::move(snapshot), std::nullopt});
  }
}

void EpisodeVideoRecorder::composeFrame(SlotVideo& v, const Snapshot& snapshot,
                                        Timing& timing) const {
  const auto start = std::chrono::steady_clock::now();
  const FrameLayout layout = frameLayout(config_, v.camera);
  v.frame.create(layout.size(), CV_8UC3);
  imagePanel(snapshot.rgb.data(), snapshot.saliency.data(), snapshot.fired != 0, v.camera, v.image,
             v.fired_mask, v.frame(layout.rgb()));
  depthPanel(snapshot.depth.data(), v.camera, config_.max_depth_m, v.depth,
             v.frame(layout.depth()));
  mapPanel({v.grid, snapshot.occupancy, snapshot.map_saliency, snapshot.origin, snapshot.path,
            snapshot.true_pose, snapshot.estimated, v.goals},
           v.cells, v.frame(layout.map()));
  v.caption_template.copyTo(v.frame(layout.caption()));
  char line[160];
  // The action chosen at this frame; the success of the one that led to it.
  std::snprintf(line, sizeof line, "step %d   %s   %s   last action success %d", snapshot.step,
                actionName(snapshot.action), modeName(snapshot.mode), snapshot.action_success);
  v.caption = line;
  putLine(v.frame, v.caption, layout.panel + 18, {255, 255, 255});
  const auto composed = std::chrono::steady_clock::now();
  v.writer->write(v.frame);
  ++timing.frames;
  timing.compose_s += std::chrono::duration<double>(composed - start).count();
  timing.encode_s +=
      std::chrono::duration<double>(std::chrono::steady_clock::now() - composed).count();
}

void EpisodeVideoRecorder::queue(Job job) {
  ++job.video->pending;
  background_->jobs.push_back(std::move(job));
  startBackground();
}

void EpisodeVideoRecorder::startBackground() {
  Background& b = *background_;
  if (!b.arena || b.draining || b.jobs.empty()) return;
  b.draining = true;
  b.arena->enqueue([this] { runBackground(); });
}

std::vector<EpisodeVideoRecorder::Job> EpisodeVideoRecorder::takeJobs(size_t limit) {
  std::vector<Job> taken;
  std::deque<Job>& jobs = background_->jobs;
  for (auto it = jobs.begin(); it != jobs.end() && taken.size() < limit;) {
    if (it->video->busy) {
      ++it;
      continue;
    }
    it->video->busy = true;  // its later jobs wait for this one
    taken.push_back(std::move(*it));
    it = jobs.erase(it);
  }
  return taken;
}

void EpisodeVideoRecorder::runJobs(std::vector<Job>& jobs, std::unique_lock<std::mutex>& lock) {
  Background& b = *background_;
  lock.unlock();
  std::vector<Timing> timings(jobs.size());
  std::vector<std::exception_ptr> errors(jobs.size());
  tbb::parallel_for(size_t{0}, jobs.size(), [&](size_t k) {
    SlotVideo& video = *jobs[k].video;
    if (video.failed) return;
    try {
      if (jobs[k].snapshot)
        composeFrame(video, *jobs[k].snapshot, timings[k]);
      else
        writeOutcome(video, *jobs[k].outcome, timings[k]);
    } catch (...) {
      video.failed = true;
      errors[k] = std::current_exception();
    }
  });
  lock.lock();
  for (size_t k = 0; k < jobs.size(); ++k) {
    jobs[k].video->busy = false;
    --jobs[k].video->pending;
    if (jobs[k].snapshot) b.free.push_back(std::move(jobs[k].snapshot));
    b.timing += timings[k];
    if (errors[k] && !b.error) b.error = errors[k];
  }
  jobs.clear();       // the videos finished here are closed under the lock
  startBackground();  // for jobs left behind while their videos were busy here
  b.done.notify_all();
}

template <typename Ready>
void EpisodeVideoRecorder::helpUntil(std::unique_lock<std::mutex>& lock, Ready ready) {
  const auto start = std::chrono::steady_clock::now();
  while (!ready()) {
    std::vector<Job> jobs = takeJobs(1);  // one at a time: the tick goes on as soon as it can
    if (jobs.empty())
      background_->done.wait(lock);
    else
      runJobs(jobs, lock);
  }
  background_->timing.wait_s +=
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

void EpisodeVideoRecorder::runBackground() {
  Background& b = *background_;
  std::unique_lock<std::mutex> lock(b.mutex);
  for (;;) {
    std::vector<Job> jobs = takeJobs(SIZE_MAX);
    if (jobs.empty()) break;  // none left, or only of videos the tick is writing itself
    runJobs(jobs, lock);
  }
  b.draining = false;
  b.done.notify_all();
}

void EpisodeVideoRecorder::drain() {
  Background& b = *background_;
  std::unique_lock<std::mutex> lock(b.mutex);
  helpUntil(lock, [&] { return b.jobs.empty() && !b.draining; });
  b.raiseError();
}

int64_t EpisodeVideoRecorder::written() const { return background_->written.load(); }

EpisodeVideoRecorder::Timing EpisodeVideoRecorder::timing() const {
  const std::lock_guard<std::mutex> hold(background_->mutex);
  return background_->timing;
}

void EpisodeVideoRecorder::finish(int32_t slot, const EpisodeResult& result) {
  const std::shared_ptr<SlotVideo> video = std::move(slots_[static_cast<size_t>(slot)]);
  if (!video) return;
  if (video->steps == 0) {
    drop(*video);  // never simulated (an invalid start): no frame to show, so no video
    return;
  }
  Background& b = *background_;
  std::unique_lock<std::mutex> lock(b.mutex);
  queue({video, nullptr, result});
  helpUntil(lock, [&] { return video->pending == 0; });
  b.raiseError();
}

void EpisodeVideoRecorder::writeOutcome(SlotVideo& v, const EpisodeResult& result, Timing& timing) {
  const auto start = std::chrono::steady_clock::now();
  const int32_t p = v.frame.rows - kCaptionPx;
  v.frame(cv::Rect(0, p, v.frame.cols, kCaptionPx)).setTo(cv::Scalar(0, 0, 0));
  putLine(v.frame, v.caption, p + 18, {255, 255, 255});
  const bool success =
      config_.headline == SuccessDefinition::kCow ? result.success_cow : result.success_habitat;
  char distance[32];
  if (std::isfinite(result.distance_to_goal))
    std::snprintf(distance, sizeof distance, "%.2f m", result.distance_to_goal);
  else
    std::snprintf(distance, sizeof distance, "no path");
  char line[200];
  std::snprintf(line, sizeof line, "%s  cow %d habitat %d  SPL %.3f  distance to goal %s  %s",
                success ? "SUCCESS" : "FAILURE", result.success_cow ? 1 : 0,
                result.success_habitat ? 1 : 0, result.spl, distance,
                result.failure_reason == FailureReason::kNone
                    ? (result.stopped ? "stopped" : "")
                    : std::string(toString(result.failure_reason)).c_str());
  putLine(v.frame, line, p + 38, success ? cv::Scalar(80, 220, 80) : cv::Scalar(80, 80, 255));
  for (int32_t i = 0; i < config_.outcome_frames; ++i) v.writer->write(v.frame);
  // The outcome frame, half size, next to the video: the run report's thumbnail.
  cv::Mat thumbnail;
  cv::resize(v.frame, thumbnail, cv::Size(), 0.5, 0.5, cv::INTER_AREA);
  std::filesystem::path png = v.final_path;
  cv::imwrite(png.replace_extension(".png").string(), thumbnail);
  v.writer->finish();
  std::error_code ec;
  std::filesystem::rename(v.writer->path(), v.final_path, ec);
  if (ec) throw Error(v.final_path.string(), "cannot be written: " + ec.message());
  timing.encode_s +=
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  ++background_->written;
}

}  // namespace cow
