// The episode video recorder, whose frames are composed and encoded off the tick: every video
// is the same bytes whatever the batch, the thread count and the queue's size; a video is
// complete when finish() returns, so a result written after it never lacks its video; the
// frames waiting in the queue never exceed its bound; an error met in the background is
// raised on the tick, naming the file.
#include "io/video.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iterator>
#include <set>
#include <string>

#include <opencv2/core.hpp>
#include <opencv2/videoio.hpp>

#include "components/episode.hpp"
#include "engine/error.hpp"
#include "engine/threads.hpp"
#include "io/episodes.hpp"
#include "run/evaluator.hpp"
#include "systems/localize/oracle.hpp"
#include "tests/run/apartment.hpp"
#include "tests/support/test_support.hpp"

namespace cow {
namespace {

namespace fs = std::filesystem;

constexpr int32_t kEpisodes = 6;
const std::set<int64_t> kFilmed = {0, 2, 3, 5};

std::string readFile(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

struct FilmedRun {
  int32_t batch = 4;
  int32_t threads = 2;
  int32_t queue_frames = 32;
  // After begin(), record() and finish() (with the finished episode's index).
  std::function<void(const NavigationWorld&, int32_t slot)> started;
  std::function<void(const NavigationWorld&, const EpisodeVideoRecorder&)> ticked;
  std::function<void(int32_t slot, int64_t index)> finished;
};

// Runs the apartment's episodes with videos of kFilmed in `dir`.
void film(const FilmedRun& run, const fs::path& dir) {
  const ThreadLimit limit(run.threads);
  const testing::Apartment& a = testing::apartment(kEpisodes);
  Config config = presetConfig("robothor-like");
  config.batch_size = run.batch;
  config.max_steps = 25;
  const ObjectNavDataset dataset = a.dataset();
  OracleLocalizer oracle;
  NavigationSetup setup = navigationSetupFor(config);
  setup.rgb_readers = RgbReaders::kMarkedSlots;  // as cow eval: colour for the filmed slots
  NavigationWorld world(
      setup, [&](const std::string&) { return a.scene; }, oracle, config.categories);
  VideoConfig video_config;
  video_config.dir = dir;
  video_config.queue_frames = run.queue_frames;
  EpisodeVideoRecorder videos(video_config, kFilmed, world.capacity());
  EvaluatorObserver observer;
  observer.started = [&](int32_t slot) {
    if (videos.begin(world, slot)) world.observeRgb(slot);
    if (run.started) run.started(world, slot);
  };
  observer.ticked = [&] {
    videos.record(world);
    if (run.ticked) run.ticked(world, videos);
  };
  observer.finished = [&](int32_t slot, const EpisodeResult& r) {
    videos.finish(slot, r);
    if (run.finished) run.finished(slot, r.index);
  };
  Evaluator evaluator(world, datasetEpisodes(dataset), {}, observer);
  while (!evaluator.done()) evaluator.tick();
  EXPECT_EQ(videos.written(), static_cast<int64_t>(kFilmed.size()));
}

class VideoRecorderTest : public ::testing::Test {
 protected:
  testing::TempDir temp_{"cow-video-recorder"};
  const fs::path dir_ = temp_.path() / "videos";
};

TEST_F(VideoRecorderTest, SameBytesWhateverTheBatchThreadsAndQueue) {
  FilmedRun serial;
  serial.batch = 1, serial.threads = 1, serial.queue_frames = 1;
  film(serial, dir_ / "serial");
  FilmedRun wide;
  wide.batch = 4, wide.threads = 2, wide.queue_frames = 64;
  film(wide, dir_ / "wide");
  for (const int64_t id : kFilmed) {
    for (const char* extension : {".mp4", ".png"}) {
      const std::string name = "episode_" + std::to_string(id) + extension;
      const std::string a = readFile(dir_ / "serial" / name);
      ASSERT_GT(a.size(), 1000u) << name;
      EXPECT_EQ(a, readFile(dir_ / "wide" / name)) << name;
    }
  }
  for (const auto& entry : fs::directory_iterator(dir_ / "wide"))
    EXPECT_NE(entry.path().extension(), ".part") << entry.path();
}

TEST_F(VideoRecorderTest, AVideoIsCompleteWhenFinishReturns) {
  FilmedRun run;
  int64_t checked = 0;
  run.finished = [&](int32_t, int64_t index) {
    if (!kFilmed.contains(index)) return;
    const fs::path video = dir_ / ("episode_" + std::to_string(index) + ".mp4");
    ASSERT_TRUE(fs::exists(video)) << video;
    EXPECT_FALSE(fs::exists(fs::path(video).concat(".part")));
    EXPECT_TRUE(fs::exists(fs::path(video).replace_extension(".png")));
    cv::VideoCapture capture(video.string(), cv::CAP_FFMPEG);
    ASSERT_TRUE(capture.isOpened()) << video;
    EXPECT_GT(capture.get(cv::CAP_PROP_FRAME_COUNT), VideoConfig{}.outcome_frames);
    // The filmed slot was rendered in colour (the others need none): its RGB panel is not black.
    cv::Mat frame;
    ASSERT_TRUE(capture.read(frame));
    EXPECT_GT(cv::mean(frame(cv::Rect(0, 0, 224, 224)))[1], 20.0) << video;
    ++checked;
  };
  film(run, dir_);
  EXPECT_EQ(checked, static_cast<int64_t>(kFilmed.size()));
}

TEST_F(VideoRecorderTest, QueuedFramesStayWithinTheBound) {
  FilmedRun run;
  run.queue_frames = 2;  // fewer than the 4 slots filmed at once
  std::set<int32_t> filmed_slots;
  int64_t recorded = 0;  // frames given to record(), over the run
  run.started = [&](const NavigationWorld& world, int32_t slot) {
    if (kFilmed.contains(world.episodeIndex(slot))) filmed_slots.insert(slot);
  };
  run.ticked = [&](const NavigationWorld& world, const EpisodeVideoRecorder& videos) {
    for (const int32_t slot : filmed_slots)
      recorded += world.table().get(kActive)[static_cast<size_t>(slot)] != 0;
    EXPECT_LE(recorded - videos.timing().frames, run.queue_frames);
  };
  run.finished = [&](int32_t slot, int64_t) { filmed_slots.erase(slot); };
  film(run, dir_);
  EXPECT_GT(recorded, 4 * 10);
}

TEST_F(VideoRecorderTest, AnErrorWritingAVideoIsRaisedNamingTheFile) {
  FilmedRun run;
  // The folder disappears under the open videos: the first one to finish cannot be renamed
  // into place.
  run.started = [&](const NavigationWorld&, int32_t) { fs::remove_all(dir_); };
  try {
    film(run, dir_);
    FAIL() << "no error";
  } catch (const Error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find((dir_ / "episode_").string()), std::string::npos) << what;
    EXPECT_NE(what.find("cannot be written"), std::string::npos) << what;
  }
}

}  // namespace
}  // namespace cow
