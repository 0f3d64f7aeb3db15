// End-to-end throughput of the batched ObjectNav loop (render, failure check, odometry, oracle
// localizer, mapping, FBE policy, act, metrics), measured as cow profile does (run/profile.hpp):
// - on a generated house, steps/s against batch size with each system's share of the tick and
//   the table's memory per slot, one "eval" line per batch size;
// - the cost of the sensor noise step (habitat-like's RGB and depth noise): steps/s with and
//   without it, medians of three alternating runs, and the step's own share of the noisy tick
//   (the episodes themselves differ with noise, and so does the work of the other steps), and
//   the table's memory per slot with and without it, one "eval_sensor_noise" line per noise
//   batch;
// - the preset's whole built-in benchmark run to its end, one "eval_benchmark" line per benchmark
//   batch: steps/s with every house load in it, the time per house and its share;
// - the loop with episode videos (io/video) of every episode in H.264 and in MPEG-4, and of the
//   first four episodes in H.264, against the loop without (medians of three alternating runs
//   each), with the recording's time per frame, composing and encoding: one "eval_video" line
//   each;
// - with a CLIP weights file (bench_clip --write-weights), the loop with the clip-gradcam
//   localizer in bf16 at batch 64 against the model's own Grad-CAM rate on as many frames in the
//   same run: one "eval_clip" line.
//
// Usage: bench_eval [seconds per batch, default 3] [batches, default 1,16,64,256]
//                   [video batches, default 64; 0: none] [noise batches, default 256; 0: none]
//                   [benchmark batches, default 64; 0: none] [CLIP weights, default none]
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <limits>
#include <map>
#include <memory>
#include <optional>
#include <random>
#include <set>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "bench/bench_scene.hpp"
#include "bench/bench_util.hpp"
#include "engine/config.hpp"
#include "engine/threads.hpp"
#include "io/video.hpp"
#include "run/benchmark.hpp"
#include "run/evaluator.hpp"
#include "run/houses.hpp"
#include "run/localizer_setup.hpp"
#include "run/profile.hpp"
#include "run/world.hpp"
#include "scenes/categories.hpp"
#include "scenes/episodes.hpp"
#include "systems/localize/oracle.hpp"

int main(int argc, char** argv) {
  using namespace cow;
  const double seconds = argc > 1 ? std::atof(argv[1]) : 3.0;
  std::vector<int32_t> batches = {1, 16, 64, 256};
  if (argc > 2) {
    const auto parsed = bench::parseBatchList("bench_eval", argv[2]);
    if (!parsed) return 2;
    batches = *parsed;
  }
  // A batch list argument where "0" means none; absent, the default.
  const auto optionalBatches = [&](int index, std::vector<int32_t> fallback) {
    if (argc <= index) return std::optional(fallback);
    if (std::string(argv[index]) == "0") return std::optional(std::vector<int32_t>{});
    return bench::parseBatchList("bench_eval", argv[index]);
  };
  const auto video_parsed = optionalBatches(3, {64});
  const auto noise_parsed = optionalBatches(4, {256});
  const auto benchmark_parsed = optionalBatches(5, {64});
  if (!video_parsed || !noise_parsed || !benchmark_parsed) return 2;
  const std::vector<int32_t> benchmark_batches = *benchmark_parsed;
  const std::vector<int32_t> video_batches = *video_parsed;
  const std::vector<int32_t> noise_batches = *noise_parsed;
  const std::string clip_weights = argc > 6 && std::string(argv[6]) != "0" ? argv[6] : "";
  const std::string preset = "habitat-like";
  const bench::BenchHouse house = bench::benchHouse(preset, 0);
  const SampledEpisodes sampled = bench::benchEpisodes(house, preset, 1024);
  const std::vector<ObjectNavEpisode>& episodes = sampled.episodes;
  std::printf("{\"bench\":\"eval_setup\",\"house\":\"%s\",\"episodes\":%zu}\n",
              house.scene.name.c_str(), episodes.size());

  const std::filesystem::path video_dir =
      std::filesystem::temp_directory_path() / "cow_bench_videos";
  // One measurement: steps/s of the loop at `batch`, with videos of every episode in `filmed`'s
  // codec, or without; with the preset's sensor noise or without.
  // localizer: the oracle when null.
  const auto measure = [&](int32_t batch, std::optional<VideoCodec> filmed, bool noisy = true,
                           int64_t filmed_count = -1, Localizer* localizer = nullptr,
                           int64_t warmup_ticks = 1) {
    Config config = presetConfig(preset);
    config.batch_size = batch;
    if (!noisy) config.sensor_noise.rgb = config.sensor_noise.depth = false;
    NavigationSetup setup = navigationSetupFor(config);
    // As cow eval: colour only for the slots filmed.
    setup.rgb_readers = filmed ? RgbReaders::kMarkedSlots : RgbReaders::kNone;
    HouseLoader loader = [&](const std::string&) { return house.scene; };
    OracleLocalizer oracle;
    NavigationWorld world(setup, loader, localizer != nullptr ? *localizer : oracle,
                          setup.config.categories);
    std::vector<EpisodeToRun> runs;
    std::set<int64_t> ids;
    for (size_t i = 0; i < episodes.size(); ++i) {
      const ObjectNavEpisode& e = episodes[i];
      runs.push_back({static_cast<int64_t>(i), &e,
                      sampled.goals_by_category.at(goalsKey(e.scene_id, e.object_category))});
      if (filmed_count < 0 || static_cast<int64_t>(i) < filmed_count)
        ids.insert(static_cast<int64_t>(i));
    }
    VideoConfig video_config;
    video_config.dir = video_dir;
    video_config.encoding.codec = filmed.value_or(VideoCodec::kH264);
    EpisodeVideoRecorder videos(video_config, filmed ? ids : std::set<int64_t>{}, batch);
    EvaluatorObserver observer;
    observer.started = [&](int32_t slot) {
      if (videos.begin(world, slot)) world.observeRgb(slot);
    };
    observer.ticked = [&] { videos.record(world); };
    observer.finished = [&](int32_t slot, const EpisodeResult& r) { videos.finish(slot, r); };
    Evaluator evaluator(world, std::move(runs), {}, observer);
    ThroughputOptions options;
    options.seconds = seconds;
    options.warmup_ticks = warmup_ticks;  // loads the house, warms the thread pool
    nlohmann::json line = {{"bench", "eval"}};
    ThroughputSample sample = measureThroughput(world, evaluator, currentThreadLimit(), options);
    // The frames still queued when the measurement ends are part of its cost.
    const auto draining = std::chrono::steady_clock::now();
    videos.drain();
    const double drain_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - draining).count();
    sample.seconds += drain_s;
    line.update(throughputToJson(sample));
    const EpisodeVideoRecorder::Timing timing = videos.timing();
    line.update({{"videos_written", videos.written()},
                 {"video_frames", timing.frames},
                 {"video_compose_s", timing.compose_s},
                 {"video_encode_s", timing.encode_s},
                 {"video_snapshot_s", timing.snapshot_s},
                 {"video_wait_s", timing.wait_s},
                 {"video_drain_s", drain_s}});
    return line;
  };
  // A measurement without videos needs none of measure()'s video fields.
  const auto eraseVideoKeys = [](nlohmann::json& line) {
    for (const char* key : {"videos_written", "video_frames", "video_compose_s", "video_encode_s",
                            "video_snapshot_s", "video_wait_s", "video_drain_s"})
      line.erase(key);
  };
  for (int32_t batch : batches) {
    nlohmann::json line = measure(batch, std::nullopt);
    eraseVideoKeys(line);
    std::printf("%s\n", line.dump().c_str());
    std::fflush(stdout);
  }
  // Plain and filmed runs (H.264, then MPEG-4) alternate, three of each, and the medians are
  // compared: the machine's speed drifts over the seconds a measurement takes.
  constexpr int kRounds = 3;
  const auto median = [](std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v[v.size() / 2];
  };
  for (int32_t batch : noise_batches) {
    std::vector<double> clean, noisy, share;
    int64_t clean_bytes = 0, noisy_bytes = 0;
    for (int round = 0; round < kRounds; ++round) {
      const nlohmann::json without = measure(batch, std::nullopt, false);
      clean.push_back(without["steps_per_s"].get<double>());
      clean_bytes = without["bytes_per_slot"].get<int64_t>();
      const nlohmann::json with = measure(batch, std::nullopt, true);
      noisy_bytes = with["bytes_per_slot"].get<int64_t>();
      noisy.push_back(with["steps_per_s"].get<double>());
      for (const nlohmann::json& system : with["systems"])
        if (system["name"] == "sensor_noise") share.push_back(system["share"].get<double>());
    }
    const double without = median(clean), with_noise = median(noisy);
    const nlohmann::json line = {{"bench", "eval_sensor_noise"},
                                 {"batch", batch},
                                 {"steps_per_s_clean", without},
                                 {"steps_per_s_noisy", with_noise},
                                 {"noise_cost", without > 0 ? 1.0 - with_noise / without : 0.0},
                                 {"noise_step_share", median(share)},
                                 // Without depth noise render measures failure_check's change
                                 // itself, and no previous frame is kept; with it the previous
                                 // frame is kept in 16 bits of disparity.
                                 {"bytes_per_slot_clean", clean_bytes},
                                 {"bytes_per_slot_noisy", noisy_bytes}};
    std::printf("%s\n", line.dump().c_str());
    std::fflush(stdout);
  }
  // The preset's whole built-in benchmark (5 houses, 30 episodes each) at each benchmark batch,
  // run to its end: how much of a real run goes to preparing houses (read, BVH, navmesh).
  if (!benchmark_batches.empty()) {
    const Catalog catalog = Catalog::open(CatalogPaths{});
    const DefaultBenchmark files = defaultBenchmark(catalog, preset);
    const ObjectNavDataset dataset = readObjectNavDataset(files.episodes);
    for (int32_t batch : benchmark_batches) {
      Config config = presetConfig(preset);
      config.batch_size = batch;
      NavigationSetup setup = navigationSetupFor(config);
      setup.rgb_readers = RgbReaders::kNone;
      OracleLocalizer oracle;
      NavigationWorld world(setup, houseLoaderFor(files.houses, catalog), oracle,
                            setup.config.categories);
      Evaluator evaluator(world, datasetEpisodes(dataset));
      ThroughputOptions options;
      options.seconds = 0;
      options.min_ticks = std::numeric_limits<int64_t>::max();  // to the end
      nlohmann::json line = {{"bench", "eval_benchmark"},
                             {"preset", preset},
                             {"dataset_episodes", dataset.episodes.size()}};
      line.update(
          throughputToJson(measureThroughput(world, evaluator, currentThreadLimit(), options)));
      line.erase("systems");
      std::printf("%s\n", line.dump().c_str());
      std::fflush(stdout);
    }
  }
  // Videos of every episode in each codec, and of the first four only (a run's usual
  // --video 4) in H.264.
  struct Filming {
    VideoCodec codec;
    int64_t episodes;  // -1: every one
  };
  const std::vector<Filming> filmings = {
      {VideoCodec::kH264, -1}, {VideoCodec::kMpeg4, -1}, {VideoCodec::kH264, 4}};
  for (int32_t batch : video_batches) {
    std::vector<double> plain;
    std::vector<std::vector<double>> filmed(filmings.size());
    std::vector<nlohmann::json> last_filmed(filmings.size());
    for (int round = 0; round < kRounds; ++round) {
      plain.push_back(measure(batch, std::nullopt)["steps_per_s"].get<double>());
      for (size_t k = 0; k < filmings.size(); ++k) {
        last_filmed[k] = measure(batch, filmings[k].codec, true, filmings[k].episodes);
        std::filesystem::remove_all(video_dir);
        filmed[k].push_back(last_filmed[k]["steps_per_s"].get<double>());
      }
    }
    const double without = median(plain);
    for (size_t k = 0; k < filmings.size(); ++k) {
      const nlohmann::json& last = last_filmed[k];
      const double with_videos = median(filmed[k]);
      const double frames = std::max(1.0, last["video_frames"].get<double>());
      const nlohmann::json line = {
          {"bench", "eval_video"},
          {"batch", batch},
          {"codec", videoCodecName(filmings[k].codec)},
          {"filmed", filmings[k].episodes < 0 ? nlohmann::json("every episode")
                                              : nlohmann::json(filmings[k].episodes)},
          {"steps_per_s", without},
          {"steps_per_s_with_videos", with_videos},
          {"video_cost", without > 0 ? 1.0 - with_videos / without : 0.0},
          {"videos_written", last["videos_written"]},
          // Per frame, in milliseconds, from the last filmed run: composing and encoding on the
          // background thread, copying the columns and waiting (for a free snapshot or a video
          // to finish) on the tick.
          {"compose_ms_per_frame", 1e3 * last["video_compose_s"].get<double>() / frames},
          {"encode_ms_per_frame", 1e3 * last["video_encode_s"].get<double>() / frames},
          {"tick_snapshot_ms_per_frame", 1e3 * last["video_snapshot_s"].get<double>() / frames},
          {"tick_wait_ms_per_frame", 1e3 * last["video_wait_s"].get<double>() / frames}};
      std::printf("%s\n", line.dump().c_str());
    }
    std::fflush(stdout);
  }
  if (!clip_weights.empty()) {
    constexpr int32_t kClipBatch = 64;
    LocalizerConfig clip = presetConfig(preset).localizer;
    clip.method = "clip-gradcam";
    clip.weights = clip_weights;
    clip.precision = "bf16";
    LoadedLocalizer loaded = loadLocalizer(clip, 0.0f);
    // Three warm-up ticks: the first encodes the prompt ensemble of the goals it meets.
    nlohmann::json line = measure(kClipBatch, std::nullopt, true, -1, loaded.localizer.get(), 3);
    line.update(
        {{"bench", "eval_clip"}, {"localizer", clip.method}, {"precision", clip.precision}});
    eraseVideoKeys(line);
    // The model alone: Grad-CAM of a batch of frames (random pixels, one text feature), as many
    // calls as fill the same time.
    nn::ClipModel& model = loaded.clip->model;
    const int64_t size = model.imageSize(), e = model.embedDim(), g = model.architecture().grid();
    std::vector<float> pixels(static_cast<size_t>(kClipBatch * 3 * size * size));
    std::mt19937 rng(5);
    std::normal_distribution<float> normal(0.0f, 1.0f);
    for (float& p : pixels) p = normal(rng);
    std::vector<float> text(static_cast<size_t>(kClipBatch * e),
                            1.0f / std::sqrt(static_cast<float>(e)));
    std::vector<float> relevance(static_cast<size_t>(kClipBatch * g * g)),
        scores(static_cast<size_t>(kClipBatch)), features(static_cast<size_t>(kClipBatch * e));
    const auto gradCam = [&] {
      model.gradCam(pixels, kClipBatch, text, relevance, scores, features);
    };
    gradCam();
    int64_t calls = 0;
    const double start = bench::now();
    while (calls < 3 || bench::now() - start < seconds) {
      gradCam();
      ++calls;
    }
    const double gradcam_images_per_s =
        static_cast<double>(calls * kClipBatch) / (bench::now() - start);
    const double steps_per_s = line["steps_per_s"].get<double>();
    line.update({{"gradcam_images_per_s", gradcam_images_per_s},
                 {"run_over_gradcam", steps_per_s / gradcam_images_per_s}});
    std::printf("%s\n", line.dump().c_str());
    std::fflush(stdout);
  }
  return 0;
}
