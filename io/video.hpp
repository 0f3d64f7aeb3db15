// Episode videos: one MP4 per selected episode, one frame per step, composed from the batch's
// columns after each tick. Side by side: the RGB frame with the localizer's saliency over it
// and the fired region outlined; the depth, colour-mapped; the agent's top-down map with its
// frontier, A* path, estimated and true pose and the goal instances (cropped to what is known,
// zoomed in steps); under them a caption
// (step, action, explore mode, action success). The episode's last frame is held for about a
// second with its outcome (success, SPL, distance to goal).
//
// The tick only copies the columns a frame shows into a snapshot, queued in a bounded queue;
// composing and encoding run off the tick, in a low-priority task arena of their own that the
// thread pool serves when the systems leave it idle (videos in parallel, each video's frames in
// order). When the tick has to wait (the queue full, a video finishing) it writes queued frames
// itself instead of idling; with one thread it is the only writer. Each video gets the same
// frames in the same order, so the files are the same bytes wherever they were made. The
// recorder only reads the world, so recording cannot change any result.
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <mutex>
#include <set>
#include <vector>

#include "run/world.hpp"
#include "systems/metrics.hpp"
#include "video/mp4_writer.hpp"

namespace cow {

struct VideoConfig {
  std::filesystem::path dir;  // episode_<id>.mp4 files go here (created on the first video)
  Mp4WriterOptions encoding;  // codec and quality; at encoding.fps (10) frames, one a step
  int32_t panel_px = 224;     // height of each panel (the map is square); the camera's: no scaling
  float max_depth_m = 8.0f;   // the depth colour map spans 0..max_depth_m (black: no hit)
  int32_t outcome_frames = 10;  // the last frame, with the outcome, is written this many times
  // Snapshots waiting to be composed or being composed (about 0.9 MB each at 224 x 224): a
  // tick that finds them all in use waits for one, so a slow disk or encoder holds memory at
  // this bound instead of growing a backlog.
  int32_t queue_frames = 32;
  SuccessDefinition headline = SuccessDefinition::kCow;  // the outcome's SUCCESS / FAILURE
};

// The file an episode's video is written to: dir/episode_<index>.mp4, by its position in the
// dataset (a dataset's own ids may hold any character).
std::filesystem::path episodeVideoPath(const VideoConfig& config, int64_t index);

// A video of `steps` steps has steps + outcome_frames frames (one per tick the episode was
// active, STOP included, then the held outcome).
int64_t episodeVideoFrames(const VideoConfig& config, int64_t steps);

class EpisodeVideoRecorder {
 public:
  // Records the episodes whose ids are in `episodes`.
  EpisodeVideoRecorder(VideoConfig config, std::set<int64_t> episodes, int32_t capacity);
  ~EpisodeVideoRecorder();
  EpisodeVideoRecorder(const EpisodeVideoRecorder&) = delete;
  EpisodeVideoRecorder& operator=(const EpisodeVideoRecorder&) = delete;

  // Right after world.start(slot, ...): opens the slot's video when its episode is selected, and
  // says whether it did (the caller then has the world render the slot's colour:
  // NavigationWorld::observeRgb). Raises cow::Error naming the file when the writer cannot be
  // opened.
  bool begin(const NavigationWorld& world, int32_t slot);
  // After each whole tick (EvaluatorObserver::ticked, when every column of a slot describes one
  // instant): a snapshot of every active slot being recorded is queued for its next frame.
  // Raises the error of a frame that could not be written in the background.
  void record(const NavigationWorld& world);
  // After world.finish(slot, ...) returned `result`: the held outcome frames, then the file
  // is closed and renamed. Returns once the video is complete, so that a result written after
  // this call never lacks its video. Nothing for a slot that is not being recorded.
  void finish(int32_t slot, const EpisodeResult& result);
  // Waits until every queued frame is written; raises a background error.
  void drain();

  // Videos finished so far.
  int64_t written() const;

  // Where recording time goes, summed over every frame written so far.
  struct Timing {
    int64_t frames = 0;
    double compose_s = 0;   // drawing the panels and the caption (thread seconds, off the tick)
    double encode_s = 0;    // colour conversion, encoding and writing (thread seconds)
    double snapshot_s = 0;  // copying the columns on the tick
    double wait_s = 0;      // the tick waiting: for a free snapshot, or for a video to finish
    Timing& operator+=(const Timing& other);
  };
  Timing timing() const;

 private:
  struct SlotVideo;
  struct Snapshot;
  struct Job;
  struct Background;
  // Closes a video that will not be completed and removes its .part file.
  static void drop(SlotVideo& video);
  void composeFrame(SlotVideo& video, const Snapshot& snapshot, Timing& timing) const;
  void writeOutcome(SlotVideo& video, const EpisodeResult& result, Timing& timing);
  // The background's queue, all under its mutex. queue() adds a job and starts a background
  // task to write the queue when none runs (startBackground()). takeJobs() takes, in queue
  // order, the first job of each video no thread is writing (at most `limit`); runJobs()
  // writes them (the mutex unlocked meanwhile). helpUntil() is how the tick waits: it writes
  // jobs itself while there are some to take, so that it never idles while frames are queued.
  void queue(Job job);
  void startBackground();
  std::vector<Job> takeJobs(size_t limit);
  void runJobs(std::vector<Job>& jobs, std::unique_lock<std::mutex>& lock);
  template <typename Ready>
  void helpUntil(std::unique_lock<std::mutex>& lock, Ready ready);
  // The background task: writes queued jobs until none is left to take.
  void runBackground();
  VideoConfig config_;
  std::set<int64_t> episodes_;
  std::vector<std::shared_ptr<SlotVideo>> slots_;  // the videos being recorded, by slot
  std::unique_ptr<Background> background_;
};

}  // namespace cow
