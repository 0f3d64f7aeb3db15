// cow localize-bench --preset P --localizer L: how well a localizer finds objects in single
// frames, the CoW paper's Section 4.1. Frames are rendered at the benchmark's goal view points
// facing the goal; a frame is kept when its goal category is clearly in view (its box covers
// >= 0.4% of the frame and its pixels >= 0.2%; robothor-like's small objects: the box >= 0.09%).
// Every frame is then asked for every category of the preset:
//   present, empty mask                      -> FN
//   present, |M n GT| / |M| > 0.5            -> TP, else FP
//   absent (no pixel of it), non-empty mask  -> FP
// A category seen in the frame but below the thresholds is neither present nor absent and is not
// asked. F1 = TP / (TP + (FP + FN) / 2) per category; the score is their mean. The oracle scores 1.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <set>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "components/episode.hpp"
#include "components/goal.hpp"
#include "components/observation.hpp"
#include "components/saliency.hpp"
#include "engine/config.hpp"
#include "engine/error.hpp"
#include "engine/log.hpp"
#include "engine/threads.hpp"
#include "run/benchmark.hpp"
#include "run/houses.hpp"
#include "run/localizer_setup.hpp"
#include "run/world.hpp"
#include "systems/localize/clip.hpp"
#include "systems/localize/oracle.hpp"
#include "systems/render.hpp"
#include "tools/commands.hpp"
#include "tools/common.hpp"

namespace cow::tools {
namespace {

namespace fs = std::filesystem;

struct LocalizeBenchOptions {
  std::string preset = "habitat-like";
  std::string localizer = "oracle";
  std::string episodes, houses;
  int32_t per_category = 10;  // frames kept per category
  int32_t view_points = 3;    // view points tried per goal instance
  int32_t threads = 0;
  std::string out;  // optional: localize.json
  std::vector<std::string> overrides;
  CatalogOptions catalog;
  LocalizerConfig clip;
};

// One rendered frame and, per category, its ground truth in that frame.
struct BenchFrame {
  std::string scene_id;
  std::string category;  // the goal it was rendered for
  std::vector<uint8_t> rgb;
  std::vector<InstanceId> instance;
  // Per pixel: the index of the category it shows (into the preset's list), -1 for none.
  std::vector<int32_t> pixel_category;
  // Per category: 1 present, 0 absent, -1 not asked.
  std::vector<int8_t> truth;
};

struct Coverage {
  int64_t pixels = 0;
  int32_t x0 = 1 << 30, y0 = 1 << 30, x1 = -1, y1 = -1;
  double boxFraction(int64_t total) const {
    return pixels == 0 ? 0.0
                       : static_cast<double>(x1 - x0 + 1) * static_cast<double>(y1 - y0 + 1) /
                             static_cast<double>(total);
  }
};

// Whether a category is clearly in view: CoW's rule for the frame set.
bool clearlyVisible(const Coverage& c, int64_t total, bool small_objects) {
  if (c.pixels == 0) return false;
  if (small_objects) return c.boxFraction(total) >= 0.0009;
  return c.boxFraction(total) >= 0.004 && static_cast<double>(c.pixels) >= 0.002 * total;
}

struct Counts {
  int64_t present = 0, tp = 0, fp = 0, fn = 0;
  double f1() const {
    const double denominator = static_cast<double>(tp) + 0.5 * static_cast<double>(fp + fn);
    return denominator > 0 ? static_cast<double>(tp) / denominator : 0.0;
  }
};

// Scores one answer for category k: the localizer's mask (saliency > 0 where it fired) against
// the frame's pixels of k.
void score(const BenchFrame& frame, int32_t k, bool fired, std::span<const float> saliency,
           Counts& counts) {
  const int8_t truth = frame.truth[static_cast<size_t>(k)];
  int64_t mask = 0, overlap = 0;
  if (fired)
    for (size_t i = 0; i < saliency.size(); ++i)
      if (saliency[i] > 0) {
        ++mask;
        overlap += frame.pixel_category[i] == k;
      }
  if (truth == 1) {
    ++counts.present;
    if (mask == 0)
      ++counts.fn;
    else if (2 * overlap > mask)
      ++counts.tp;
    else
      ++counts.fp;
  } else if (mask > 0) {
    ++counts.fp;
  }
}

void run(const LocalizeBenchOptions& options) {
  Config config = presetConfig(options.preset);
  setConfigValue(config, "threads", std::to_string(options.threads), "--threads");
  chooseLocalizer(options.localizer, options.clip, config.localizer);
  for (const std::string& assignment : options.overrides) applyOverride(config, assignment);
  if (options.per_category < 1) throw Error("--per-category", "must be at least 1");
  if (options.view_points < 1) throw Error("--view-points", "must be at least 1");
  if (!options.out.empty()) prepareOutputDir(options.out, "--out");
  const ThreadLimit thread_limit(config.threads);
  const bool oracle = config.localizer.method == "oracle";
  // Here the oracle is the ground truth itself: any visible pixel counts.
  LoadedLocalizer loaded = loadLocalizer(config.localizer, 0.0f);
  ClipLocalizer* clip_localizer = loaded.clip_localizer;
  const Catalog catalog = openCatalog(options.catalog);
  const DefaultBenchmark files =
      chooseDataset(catalog, options.preset, options.episodes, options.houses);
  const ObjectNavDataset dataset = readObjectNavDataset(files.episodes);
  const HouseLoader loader = houseLoaderFor(files.houses, catalog);
  const NavigationSetup setup = navigationSetupFor(config);
  const Camera& camera = setup.camera;
  const int64_t pixels = static_cast<int64_t>(camera.width) * camera.height;
  const std::vector<std::string>& categories = config.categories;
  const bool small_objects = options.preset != "habitat-like";

  // The frame set: houses in dataset order, goal instances in file order, their first view
  // points, facing the goal.
  std::vector<std::string> scene_ids;
  for (const ObjectNavEpisode& e : dataset.episodes)
    if (std::find(scene_ids.begin(), scene_ids.end(), e.scene_id) == scene_ids.end())
      scene_ids.push_back(e.scene_id);
  std::vector<BenchFrame> frames;
  std::vector<int32_t> kept(categories.size(), 0);
  // The oracle reads scenes through the table; frames keep their house's index.
  std::vector<std::unique_ptr<LoadedHouse>> houses;
  std::vector<int32_t> frame_house;
  for (const std::string& scene_id : scene_ids) {
    std::unique_ptr<LoadedHouse> house = prepareHouse(scene_id, loader(scene_id), setup.navmesh);
    std::vector<uint8_t> rgb(static_cast<size_t>(pixels) * 3);
    std::vector<float> depth(static_cast<size_t>(pixels));
    std::vector<InstanceId> instance(static_cast<size_t>(pixels));
    std::vector<int32_t> pixel_category(static_cast<size_t>(pixels));
    // Instance id (0 = nothing hit) -> category index, -1 for none.
    std::vector<int32_t> category_of(house->scene.instances.size() + 1, -1);
    for (const Instance& inst : house->scene.instances) {
      const auto it = std::find(categories.begin(), categories.end(), inst.category);
      if (it != categories.end())
        category_of[static_cast<size_t>(inst.id)] = static_cast<int32_t>(it - categories.begin());
    }
    bool used = false;
    for (size_t c = 0; c < categories.size(); ++c) {
      const auto goals = dataset.goals_by_category.find(goalsKey(scene_id, categories[c]));
      if (goals == dataset.goals_by_category.end()) continue;
      for (const ObjectGoal& goal : goals->second) {
        const size_t tries =
            std::min(goal.view_points.size(), static_cast<size_t>(options.view_points));
        for (size_t v = 0; v < tries && kept[c] < options.per_category; ++v) {
          const Vec3f at = goal.view_points[v];
          const float yaw = std::atan2(-(goal.position.x - at.x), -(goal.position.z - at.z));
          renderView(camera, *house->render, Pose{at, yaw}, rgb, depth, instance);
          std::vector<Coverage> coverage(categories.size());
          for (int64_t i = 0; i < pixels; ++i) {
            const int32_t k = category_of[static_cast<size_t>(instance[static_cast<size_t>(i)])];
            pixel_category[static_cast<size_t>(i)] = k;
            if (k < 0) continue;
            Coverage& cov = coverage[static_cast<size_t>(k)];
            const int32_t x = static_cast<int32_t>(i % camera.width);
            const int32_t y = static_cast<int32_t>(i / camera.width);
            ++cov.pixels;
            cov.x0 = std::min(cov.x0, x), cov.x1 = std::max(cov.x1, x);
            cov.y0 = std::min(cov.y0, y), cov.y1 = std::max(cov.y1, y);
          }
          if (!clearlyVisible(coverage[c], pixels, small_objects)) continue;
          BenchFrame frame{scene_id, categories[c], rgb, instance, pixel_category, {}};
          frame.truth.resize(categories.size());
          for (size_t k = 0; k < categories.size(); ++k)
            frame.truth[k] = clearlyVisible(coverage[k], pixels, small_objects) ? 1
                             : coverage[k].pixels == 0                          ? 0
                                                                                : -1;
          frames.push_back(std::move(frame));
          frame_house.push_back(static_cast<int32_t>(houses.size()));
          ++kept[c];
          used = true;
        }
      }
    }
    if (used) houses.push_back(std::move(house));
  }
  logInfo("localize-bench: " + std::to_string(frames.size()) + " frames from " +
          std::to_string(houses.size()) + " houses, " + std::to_string(categories.size()) +
          " categories asked of each, localizer " + loaded.localizer->name());

  // Every (frame, category) question that has an answer to check.
  struct Question {
    int32_t frame, category;
  };
  std::vector<Question> questions;
  for (size_t f = 0; f < frames.size(); ++f)
    for (size_t k = 0; k < categories.size(); ++k)
      if (frames[f].truth[k] >= 0)
        questions.push_back({static_cast<int32_t>(f), static_cast<int32_t>(k)});

  std::vector<Counts> counts(categories.size());
  // Questions go to the localizer in chunks, which bounds the saliency buffers.
  constexpr size_t kChunk = 64;
  std::vector<float> saliency(kChunk * static_cast<size_t>(pixels));
  std::vector<int32_t> fired(kChunk);
  std::vector<std::string> goal_texts;
  for (const std::string& c : categories) goal_texts.push_back(clipGoalText(c));
  ProgressClock clock;
  for (size_t q0 = 0; q0 < questions.size(); q0 += kChunk) {
    if (clock.due())
      logInfo("localize-bench: " + std::to_string(q0) + " of " + std::to_string(questions.size()) +
              " questions asked");
    const size_t n = std::min(kChunk, questions.size() - q0);
    if (oracle) {
      // Through the agent table, as in a run: one slot per question.
      Table table(static_cast<int32_t>(n));
      table.add(kActive);
      table.add(kSceneIndex);
      table.add(kGoalIndex);
      table.add(kInstance, {camera.height, camera.width});
      addLocalizerColumns(camera.width, camera.height, table);
      std::vector<const Scene*> scenes;
      for (const auto& h : houses) scenes.push_back(&h->scene);
      for (size_t i = 0; i < n; ++i) {
        const Question& q = questions[q0 + i];
        const int32_t slot = static_cast<int32_t>(i);
        table.get(kActive)[i] = 1;
        table.get(kSceneIndex)[i] = frame_house[static_cast<size_t>(q.frame)];
        table.get(kGoalIndex)[i] = q.category;
        std::copy(frames[static_cast<size_t>(q.frame)].instance.begin(),
                  frames[static_cast<size_t>(q.frame)].instance.end(),
                  table.slot(kInstance, slot).begin());
      }
      loaded.localizer->localize({scenes, categories}, table);
      for (size_t i = 0; i < n; ++i) {
        const std::span<const float> s = table.slot(kSaliency, static_cast<int32_t>(i));
        std::copy(s.begin(), s.end(), saliency.begin() + static_cast<ptrdiff_t>(i * pixels));
        fired[i] = table.get(kLocalizerFired)[i];
      }
    } else {
      std::vector<ClipFrame> clip_frames;
      std::vector<ClipQuery> queries;
      std::map<int32_t, int32_t> frame_index;
      for (size_t i = 0; i < n; ++i) {
        const Question& q = questions[q0 + i];
        auto [it, inserted] =
            frame_index.emplace(q.frame, static_cast<int32_t>(clip_frames.size()));
        if (inserted)
          clip_frames.push_back(
              {frames[static_cast<size_t>(q.frame)].rgb, camera.width, camera.height});
        queries.push_back({it->second, goal_texts[static_cast<size_t>(q.category)]});
      }
      std::vector<ClipAnswer> answers(n);
      clip_localizer->run(clip_frames, queries,
                          std::span(saliency).first(n * static_cast<size_t>(pixels)), answers);
      for (size_t i = 0; i < n; ++i) fired[i] = answers[i].fired;
    }
    for (size_t i = 0; i < n; ++i) {
      const Question& q = questions[q0 + i];
      const BenchFrame& frame = frames[static_cast<size_t>(q.frame)];
      score(
          frame, q.category, fired[i] != 0,
          std::span(saliency).subspan(i * static_cast<size_t>(pixels), static_cast<size_t>(pixels)),
          counts[static_cast<size_t>(q.category)]);
    }
  }

  // Macro F1 over the categories that are present in some frame.
  double f1_sum = 0;
  int32_t scored = 0;
  nlohmann::json per_category = nlohmann::json::object();
  std::printf("| category | frames present | TP | FP | FN | F1 |\n|---|--:|--:|--:|--:|--:|\n");
  for (size_t k = 0; k < categories.size(); ++k) {
    const Counts& c = counts[k];
    if (c.present == 0) continue;
    f1_sum += c.f1();
    ++scored;
    std::printf("| %s | %lld | %lld | %lld | %lld | %.3f |\n", categories[k].c_str(),
                static_cast<long long>(c.present), static_cast<long long>(c.tp),
                static_cast<long long>(c.fp), static_cast<long long>(c.fn), c.f1());
    per_category[categories[k]] = {
        {"present", c.present}, {"tp", c.tp}, {"fp", c.fp}, {"fn", c.fn}, {"f1", c.f1()}};
  }
  const double macro = scored > 0 ? f1_sum / scored : 0.0;
  std::printf("\n%s on %s: macro F1 %.3f over %d categories, %zu frames, %zu questions\n",
              loaded.localizer->name(), options.preset.c_str(), macro, scored, frames.size(),
              questions.size());
  if (!options.out.empty()) {
    fs::create_directories(options.out);
    const fs::path file = fs::path(options.out) / "localize.json";
    std::ofstream out(file);
    out << nlohmann::json{{"preset", options.preset}, {"localizer", loaded.localizer->name()},
                          {"frames", frames.size()},  {"questions", questions.size()},
                          {"macro_f1", macro},        {"categories", per_category}}
               .dump(2)
        << "\n";
    if (!out) throw Error(file.string(), "cannot be written");
    std::printf("results in %s\n", file.string().c_str());
  }
}

}  // namespace

void registerLocalizeBenchCommand(CLI::App& app) {
  auto options = std::make_shared<LocalizeBenchOptions>();
  CLI::App* cmd = app.add_subcommand(
      "localize-bench", "Score a localizer on frames near goal objects (F1, CoW's Section 4.1)");
  cmd->add_option("--preset", options->preset, "habitat-like or robothor-like")
      ->capture_default_str();
  cmd->add_option("--localizer", options->localizer,
                  "oracle, clip-gradcam, clip-patch or clip-lang")
      ->capture_default_str();
  cmd->add_option(
      "--episodes", options->episodes,
      "Dataset whose goal view points give the frames; default: the built-in benchmark");
  cmd->add_option("--houses", options->houses, "Folder of its house specs");
  cmd->add_option("--per-category", options->per_category, "Frames kept per category")
      ->capture_default_str();
  cmd->add_option("--view-points", options->view_points, "View points tried per goal instance")
      ->capture_default_str();
  cmd->add_option("--threads", options->threads, "Worker threads (0: all cores)")
      ->capture_default_str();
  cmd->add_option("--out", options->out, "Folder for localize.json");
  cmd->add_option("--set", options->overrides, "Config override key=value (repeatable)");
  addCatalogOptions(*cmd, options->catalog);
  addClipOptions(*cmd, options->clip);
  cmd->callback([options] { run(*options); });
}

}  // namespace cow::tools
