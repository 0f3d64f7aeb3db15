#include "run/benchmark.hpp"

#include <algorithm>
#include <chrono>
#include <cstdio>

#include "engine/error.hpp"
#include "engine/hash.hpp"
#include "engine/log.hpp"
#include "engine/rng.hpp"
#include "engine/shared_files.hpp"
#include "run/houses.hpp"
#include "scenes/categories.hpp"
#include "scenes/house.hpp"
#include "scenes/house_generator.hpp"
#include "scenes/navmesh.hpp"
#include "scenes/scene_builder.hpp"
#include "scenes/sh3d_import.hpp"
#include "systems/render.hpp"

namespace cow {
namespace {

namespace fs = std::filesystem;

void add(EpisodeRejections& total, const EpisodeRejections& r) {
  total.off_mesh += r.off_mesh;
  total.unreachable += r.unreachable;
  total.too_close += r.too_close;
  total.too_far += r.too_far;
  total.given_up += r.given_up;
  total.goals_without_view += r.goals_without_view;
}

std::string rejectionText(const EpisodeRejections& r) {
  const std::pair<int64_t, const char*> counts[] = {
      {r.off_mesh, "off the navmesh"},   {r.unreachable, "unreachable"},
      {r.too_close, "too close"},        {r.too_far, "too far"},
      {r.given_up, "episodes given up"}, {r.goals_without_view, "goals seen from nowhere"}};
  std::string text;
  for (const auto& [n, reason] : counts) {
    if (n == 0) continue;
    text += (text.empty() ? "rejected " : ", ") + std::to_string(n) + " (" + reason + ")";
  }
  return text.empty() ? "rejected 0" : text;
}

}  // namespace

ObjectNavDataset generateEpisodes(const Catalog& catalog, const std::vector<fs::path>& files,
                                  const std::string& preset, const std::string& split,
                                  int32_t per_house, uint64_t run_seed) {
  if (per_house < 1) throw Error("--per-house", "must be at least 1");
  const std::span<const std::string_view> categories = presetCategories(preset);
  houseSeedBase(split);  // throws for an unknown split

  ObjectNavDataset dataset;
  for (const std::string_view c : categories) dataset.categories.emplace_back(c);
  EpisodeRejections total;
  for (const fs::path& file : files) {
    const auto t0 = std::chrono::steady_clock::now();
    // A GLB scene has no preset or split of its own; a house's must be the dataset's.
    const bool scan = file.extension() == ".glb";
    HouseSpec spec;
    if (!scan) {
      spec = readHouse(file);
      if (spec.preset != preset)
        throw Error(file.string(), "is a " + spec.preset + " house, not " + preset);
      if (spec.split != split)
        throw Error(file.string(), "is a " + spec.split + " house, not " + split);
    }
    const Scene scene = scan ? loadHouseScene(file, catalog) : buildScene(spec, catalog);
    const NavMesh navmesh = NavMesh::build(scene);
    const RenderScene render(scene);
    const VisibilityFn visible = visibilityByRays(
        [&render](Vec3f o, Vec3f d, float t_max) { return firstHitInstance(render, o, d, t_max); });
    // Keyed by the house itself (and the preset, as the generator is), so a house's episodes
    // do not change with the other houses in the folder.
    // A scan's by its file name.
    uint64_t state = run_seed ^ rngPurpose(preset) ^
                     (scan ? fnv1a(file.stem().string()) : houseSeed(spec.split, spec.index));
    const uint64_t seed = splitMix64(state);
    const std::string scene_id = file.stem().string();
    const auto t1 = std::chrono::steady_clock::now();
    EpisodeSamplerParams params;
    ProgressClock clock;
    params.progress = [&](int32_t drawn) {
      if (!clock.due()) return;
      std::fprintf(stderr, "%s: %d of %d episodes drawn\n", file.filename().string().c_str(), drawn,
                   per_house);
    };
    SampledEpisodes sampled =
        sampleEpisodes(scene, navmesh, scene_id, categories, visible, per_house, seed, params);
    for (ObjectNavEpisode& e : sampled.episodes) {
      e.episode_id = std::to_string(dataset.episodes.size());
      dataset.episodes.push_back(std::move(e));
    }
    size_t view_points = 0;
    for (auto& [key, goals] : sampled.goals_by_category) {
      for (const ObjectGoal& g : goals) view_points += g.view_points.size();
      dataset.goals_by_category[key] = std::move(goals);
    }
    add(total, sampled.rejected);
    const auto t2 = std::chrono::steady_clock::now();
    const auto ms = [](auto a, auto b) {
      return std::chrono::duration<double, std::milli>(b - a).count();
    };
    std::printf(
        "%s: %zu episodes, %zu goal categories, %zu view points (load %.0f ms, sample %.0f ms); "
        "%s\n",
        file.filename().string().c_str(), sampled.episodes.size(), sampled.goals_by_category.size(),
        view_points, ms(t0, t1), ms(t1, t2), rejectionText(sampled.rejected).c_str());
  }
  std::printf("%zu episodes from %zu houses; %s\n", dataset.episodes.size(), files.size(),
              rejectionText(total).c_str());
  return dataset;
}

DefaultBenchmark defaultBenchmark(const Catalog& catalog, const std::string& preset,
                                  const std::string& split) {
  houseSeedBase(split);  // an unknown split fails here, before anything is written
  if (preset == kSh3dExamplesPreset && split != "val")
    throw Error(split, "the sh3d-examples homes are one split, val");
  // The example homes' houses are only as their importer makes them: its version names them.
  const std::string importer =
      preset == kSh3dExamplesPreset ? "-import" + std::to_string(kSh3dImportVersion) : "";
  const fs::path dir = cowCacheDir() / "benchmark" /
                       ("v1-" + preset + importer + (split == "val" ? "" : "-" + split));
  const DefaultBenchmark benchmark{dir / "episodes.json.gz", dir / "houses"};
  if (fs::exists(benchmark.episodes)) return benchmark;
  // One process generates it; others started at the same time (MPI ranks, parallel runs) wait
  // for it and then reuse its files.
  std::error_code ec;
  fs::create_directories(dir, ec);
  const BuildLock generating(dir / ".generating");
  if (fs::exists(benchmark.episodes)) return benchmark;
  logInfo("generating the built-in " + preset + " " + split + " episodes into " + dir.string() +
          " (once; later runs reuse it)");
  fs::create_directories(benchmark.houses);
  const CategoryTable table = CategoryTable::load();
  std::vector<fs::path> files;
  if (preset == kSh3dExamplesPreset) {
    for (const ImportedHome& home :
         writeSh3dExampleHouses(catalog, table, catalog.paths().application_jar, benchmark.houses))
      files.insert(files.end(), home.files.begin(), home.files.end());
  } else {
    for (int32_t i = 0; i < kDefaultBenchmarkHouses; ++i) {
      const HouseSpec spec = generateHouse(catalog, table, preset, split, i);
      char name[96];
      std::snprintf(name, sizeof name, "%s_%s_%04d.json", preset.c_str(), split.c_str(), i);
      files.push_back(benchmark.houses / name);
      writeHouse(files.back(), spec);
    }
  }
  const ObjectNavDataset dataset =
      generateEpisodes(catalog, files, preset, split, kDefaultBenchmarkEpisodes, 0);
  // Written under a temporary name and renamed: an interrupted generation leaves no half file.
  // (still ending in .json.gz, which says it is compressed)
  const fs::path partial = uniqueTempPath(dir / "episodes") += ".json.gz";
  writeObjectNavDataset(partial, dataset);
  fs::rename(partial, benchmark.episodes);
  return benchmark;
}

DefaultBenchmark chooseDataset(const Catalog& catalog, const std::string& preset,
                               const std::string& episodes, const std::string& houses,
                               const std::string& split) {
  DefaultBenchmark chosen{episodes, houses};
  if (chosen.episodes.empty()) {
    const DefaultBenchmark benchmark = defaultBenchmark(catalog, preset, split);
    chosen.episodes = benchmark.episodes;
    if (chosen.houses.empty()) chosen.houses = benchmark.houses;
  }
  if (chosen.houses.empty()) chosen.houses = chosen.episodes.parent_path() / "houses";
  return chosen;
}

void keepEpisodeCategories(ObjectNavDataset& dataset, const std::vector<std::string>& keep,
                           const std::vector<std::string>& categories, const fs::path& file) {
  if (keep.empty()) return;
  const auto kept = [&keep](const std::string& c) {
    return std::find(keep.begin(), keep.end(), c) != keep.end();
  };
  for (const std::string& c : keep)
    if (std::find(categories.begin(), categories.end(), c) == categories.end())
      throw Error("episode_categories", "'" + c + "' is not one of the run's categories");
  std::erase_if(dataset.episodes,
                [&](const ObjectNavEpisode& e) { return !kept(e.object_category); });
  if (dataset.episodes.empty())
    throw Error(file.string(), "holds no episode of the episode_categories");
}

}  // namespace cow
