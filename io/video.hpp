// Episode videos: one MP4 per selected episode, one frame per step, composed from the batch's
// columns after each tick. Side by side: the RGB frame with the localizer's saliency over it
// and the fired region outlined; the depth, colour-mapped; the agent's top-down map with its
// frontier, A* path, estimated and true pose and the goal instances (cropped to what is known,
// zoomed in steps); under them a caption
// (step, action, explore mode, action success). The episode's last frame is held for about a
// second with its outcome (success, SPL, distance to goal).
//
// The recorder only reads the world, so recording cannot change any result.
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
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

  // Right after world.start(slot, ...): opens the slot's video when its episode is selected.
  // Raises cow::Error naming the file when the writer cannot be opened.
  void begin(const NavigationWorld& world, int32_t slot);
  // After each whole tick (EvaluatorObserver::ticked, when every column of a slot describes one
  // instant): one frame for every active slot being recorded (composed and
  // encoded in parallel across slots).
  void record(const NavigationWorld& world);
  // After world.finish(slot, ...) returned `result`: the held outcome frames, then the file
  // is closed. Nothing for a slot that is not being recorded.
  void finish(int32_t slot, const EpisodeResult& result);

  // Videos finished so far.
  int64_t written() const { return written_; }

  // Where recording time goes, summed over every frame so far (thread seconds: frames are
  // made in parallel across slots).
  struct Timing {
    int64_t frames = 0;
    double compose_s = 0;  // drawing the panels and the caption
    double encode_s = 0;   // colour conversion, MPEG-4 encoding and writing
    Timing& operator+=(const Timing& other) {
      frames += other.frames, compose_s += other.compose_s, encode_s += other.encode_s;
      return *this;
    }
  };
  Timing timing() const;

 private:
  struct SlotVideo;
  // Closes a video that will not be completed and removes its .part file.
  static void drop(std::unique_ptr<SlotVideo>& video);
  VideoConfig config_;
  std::set<int64_t> episodes_;
  std::vector<std::unique_ptr<SlotVideo>> slots_;
  int64_t written_ = 0;
  Timing finished_timing_;  // of the videos already finished
};

}  // namespace cow
