// The learned and the random explorer's act() against FBE's on the same table: a world of B slots
// on the generated house, run for some ticks under the learned explorer (its table holds FBE's
// columns too), then each policy's act() repeated on that state. The network is the default shape
// of cow.learn.network (depth 64 x 64, convolutions [16, 8, 4], [32, 4, 2], [32, 3, 1], fc 128,
// GRU 128) with random weights, or a trained file given as the third argument. One JSON line per
// batch size: ns per slot of each (wall time over the slots act() processes, exploiting ones
// included), how many slots the network ran on, and the network's share (learned less random:
// both run FBE's mode decision and exploit, random's own draws cost next to nothing). Usage:
// bench_explorer [seconds per measurement, default 2] [batches, default 1,16,64]
//                       [network.safetensors]
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "bench/bench_scene.hpp"
#include "bench/bench_util.hpp"
#include "components/episode.hpp"
#include "components/explore.hpp"
#include "engine/config.hpp"
#include "engine/rng.hpp"
#include "nn/safetensors.hpp"
#include "run/evaluator.hpp"
#include "run/houses.hpp"
#include "run/world.hpp"
#include "scenes/categories.hpp"
#include "scenes/episodes.hpp"
#include "systems/localize/oracle.hpp"
#include "systems/policy/learned.hpp"

namespace {

// The default network's tensors, uniform in +-1/sqrt(inputs) as torch initializes them.
void writeDefaultNetwork(const std::filesystem::path& path) {
  using cow::nn::TensorToWrite;
  const std::map<std::string, std::vector<int64_t>> shapes = {
      {"conv1.weight", {16, 1, 8, 8}},  {"conv1.bias", {16}},
      {"conv2.weight", {32, 16, 4, 4}}, {"conv2.bias", {32}},
      {"conv3.weight", {32, 32, 3, 3}}, {"conv3.bias", {32}},
      {"fc.weight", {128, 512}},        {"fc.bias", {128}},
      {"gru.weight_ih", {384, 132}},    {"gru.weight_hh", {384, 128}},
      {"gru.bias_ih", {384}},           {"gru.bias_hh", {384}},
      {"actor.weight", {3, 128}},       {"actor.bias", {3}},
      {"critic.weight", {1, 128}},      {"critic.bias", {1}}};
  cow::Rng rng(1);
  std::vector<std::vector<float>> values;
  std::vector<TensorToWrite> tensors;
  for (const auto& [name, shape] : shapes) {
    int64_t count = 1, inputs = 1;
    for (size_t d = 0; d < shape.size(); ++d) {
      count *= shape[d];
      if (d > 0) inputs *= shape[d];
    }
    const float bound = 1.0f / std::sqrt(static_cast<float>(shape.size() > 1 ? inputs : count));
    std::vector<float>& v = values.emplace_back(static_cast<size_t>(count));
    for (float& x : v) x = bound * (2.0f * rng.uniformFloat() - 1.0f);
  }
  size_t i = 0;
  for (const auto& [name, shape] : shapes)
    tensors.push_back({name, cow::nn::DType::kF32, shape, values[i++]});
  cow::nn::writeSafetensors(path, tensors,
                            {{"cow_explorer",
                              R"({"backbone": "depth-cnn", "input_size": 64, "depth_max_m": 5.0,
            "conv": [[16, 8, 4], [32, 4, 2], [32, 3, 1]], "fc": 128, "hidden": 128,
            "clip_dim": 512, "actions": [1, 2, 3]})"}});
}

}  // namespace

int main(int argc, char** argv) {
  using namespace cow;
  const double seconds = argc > 1 ? std::atof(argv[1]) : 2.0;
  std::vector<int32_t> batches = {1, 16, 64};
  if (argc > 2) {
    const auto parsed = bench::parseBatchList("bench_explorer", argv[2]);
    if (!parsed) return 2;
    batches = *parsed;
  }
  const bool given = argc > 3;
  const std::filesystem::path network =
      given ? std::filesystem::path(argv[3])
            : std::filesystem::temp_directory_path() / "cow_bench_explorer.safetensors";
  if (!given) writeDefaultNetwork(network);

  const std::string preset = "habitat-like";
  const bench::BenchHouse house = bench::benchHouse(preset, 0);
  const SampledEpisodes sampled = bench::benchEpisodes(house, preset, 256);

  for (int32_t batch : batches) {
    Config config = presetConfig(preset);
    config.batch_size = batch;
    const NavigationSetup setup = navigationSetupFor(config);
    LearnedExplorer learned(network, setup.fbe, batch);
    FbePolicy fbe(setup.fbe, batch);
    RandomExplorer random_walk(setup.fbe, batch);
    const HouseLoader loader = [&](const std::string&) { return house.scene; };
    OracleLocalizer oracle;
    NavigationWorld world(setup, loader, oracle, setup.config.categories, &learned);
    std::vector<EpisodeToRun> runs;
    for (size_t i = 0; i < sampled.episodes.size(); ++i) {
      const ObjectNavEpisode& e = sampled.episodes[i];
      runs.push_back({static_cast<int64_t>(i), &e,
                      sampled.goals_by_category.at(goalsKey(e.scene_id, e.object_category))});
    }
    Evaluator evaluator(world, std::move(runs), {}, {});
    for (int t = 0; t < 30 && !evaluator.done(); ++t) evaluator.tick();

    // ns per slot of `policy`'s act() on the table as the ticks left it.
    const auto measure = [&](Policy& policy) {
      int64_t slots = 0, calls = 0;
      const double t0 = bench::now();
      while (bench::now() - t0 < seconds || calls < 5) {
        slots += policy.act(world.table());
        ++calls;
      }
      return (bench::now() - t0) * 1e9 / static_cast<double>(std::max<int64_t>(slots, 1));
    };
    int32_t exploring = 0;  // the slots the network runs on (the others exploit)
    const Table& table = world.table();
    for (int32_t s = 0; s < batch; ++s)
      exploring +=
          table.get(kActive)[static_cast<size_t>(s)] != 0 &&
          table.get(kFbeMode)[static_cast<size_t>(s)] != static_cast<int32_t>(FbeMode::kExploit);
    const double fbe_ns = measure(fbe);
    const double random_ns = measure(random_walk);
    const double learned_ns = measure(learned);
    const nlohmann::json line = {{"bench", "explorer_act"},
                                 {"batch", batch},
                                 {"exploring_slots", exploring},
                                 {"fbe_ns_per_slot", fbe_ns},
                                 {"random_ns_per_slot", random_ns},
                                 {"learned_ns_per_slot", learned_ns},
                                 {"network_ns_per_slot", learned_ns - random_ns}};
    std::printf("%s\n", line.dump().c_str());
    std::fflush(stdout);
  }
  if (!given) std::filesystem::remove(network);
  return 0;
}
