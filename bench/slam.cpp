// Drift-corrected mapping against dead reckoning and the true pose, on the robothor-like bench
// house with RoboTHOR's actuation noise and twice it: per (noise scale, odometry) one
// "slam_quality" line with Success, SPL and SoftSPL (the headline, CoW's), and the absolute
// trajectory error (EpisodeResult::ate, the RMSE of the estimated position over the steps, m):
// its median and 90th percentile over the episodes, and its median over the episodes that ran
// 300 steps or more. All six runs play the same episodes. Then the drift over whole 500-step
// episodes: the first drift_episodes of them with a localizer that never fires, so FBE explores
// to the step limit ("slam_drift": ATE and final position error, medians). Last, the cost in
// steps/s at each cost batch: slam against dead reckoning, medians of three alternating runs
// ("slam_cost", on 1024 episodes of the house).
// Usage: bench_slam [episodes, default 128] [batch, default 32]
//        [cost batches, default 256; 0: none] [seconds per cost run, default 4]
//        [drift episodes, default 32]
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "bench/bench_scene.hpp"
#include "bench/bench_util.hpp"
#include "components/episode.hpp"
#include "components/odometry.hpp"
#include "components/saliency.hpp"
#include "engine/config.hpp"
#include "run/evaluator.hpp"
#include "run/world.hpp"
#include "scenes/episodes.hpp"
#include "systems/localize/localizer.hpp"
#include "systems/localize/oracle.hpp"

namespace {

using namespace cow;

// Sees nothing anywhere: the explorer explores until the step limit.
class BlindLocalizer final : public Localizer {
 public:
  const char* name() const override { return "blind"; }
  void localize(const LocalizeInputs&, Table& table) override {
    for (float& s : table.get(kSaliency)) s = 0;
    for (int32_t& f : table.get(kLocalizerFired)) f = 0;
  }
};

double quantile(std::vector<double> v, double q) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[static_cast<size_t>(q * static_cast<double>(v.size() - 1) + 0.5)];
}

}  // namespace

int main(int argc, char** argv) {
  const int32_t episode_count = argc > 1 ? std::atoi(argv[1]) : 128;
  const int32_t batch = argc > 2 ? std::atoi(argv[2]) : 32;
  std::vector<int32_t> cost_batches = {256};
  if (argc > 3) {
    if (std::string(argv[3]) == "0") {
      cost_batches.clear();
    } else {
      const auto parsed = bench::parseBatchList("bench_slam", argv[3]);
      if (!parsed) return 2;
      cost_batches = *parsed;
    }
  }
  const double seconds = argc > 4 ? std::atof(argv[4]) : 4.0;
  const int32_t drift_episodes = argc > 5 ? std::atoi(argv[5]) : 32;
  if (episode_count < 1 || batch < 1 || !(seconds > 0) || drift_episodes < 0) {
    std::fprintf(stderr, "bench_slam: episodes and batch must be positive\n");
    return 2;
  }
  const std::string preset = "robothor-like";
  const bench::BenchHouse house = bench::benchHouse(preset, 0);
  const SampledEpisodes sampled = bench::benchEpisodes(house, preset, episode_count);
  // The cost runs keep every slot of the largest batch busy for their seconds.
  const SampledEpisodes many = bench::benchEpisodes(house, preset, cost_batches.empty() ? 1 : 1024);
  std::printf("{\"bench\":\"slam_setup\",\"house\":\"%s\",\"episodes\":%zu}\n",
              house.scene.name.c_str(), sampled.episodes.size());

  struct Outcome {
    double steps_per_s = 0, slam_share = 0;
    std::vector<EpisodeResult> results;
    std::vector<double> ate, ate_long;  // per finished episode; those of >= 300 steps
    std::vector<double> final_error;    // per finished episode, metres
  };
  OracleLocalizer oracle;
  BlindLocalizer blind;
  // Runs the first `limit` episodes (all of them, or for `budget_s` seconds when positive) at
  // `slots`, localized by `localizer`.
  const auto run = [&](float noise_scale, OdometryMode odometry, int32_t slots, double budget_s,
                       Localizer& localizer, size_t limit = SIZE_MAX,
                       const SampledEpisodes* episodes = nullptr) {
    const SampledEpisodes& pool = episodes != nullptr ? *episodes : sampled;
    Config config = presetConfig(preset);
    config.batch_size = slots;
    config.actuation_noise_scale = noise_scale;
    config.odometry = odometry;
    const NavigationSetup setup = navigationSetupFor(config);
    NavigationWorld world(
        setup, [&](const std::string&) { return house.scene; }, localizer, setup.config.categories);
    std::vector<EpisodeToRun> runs;
    for (size_t i = 0; i < std::min(limit, pool.episodes.size()); ++i) {
      const ObjectNavEpisode& e = pool.episodes[i];
      runs.push_back({static_cast<int64_t>(i), &e,
                      pool.goals_by_category.at(goalsKey(e.scene_id, e.object_category))});
    }
    // Per slot: the position error after its last tick.
    std::vector<double> last_error(static_cast<size_t>(slots), 0.0);
    Outcome out;
    EvaluatorObserver observer;
    observer.ticked = [&] {
      const auto active = world.table().get(kActive);
      const auto truth = world.table().get(kTruePose);
      const auto estimate = world.table().get(kEstimatedPose);
      for (int32_t s = 0; s < slots; ++s) {
        if (active[s] == 0) continue;
        const Vec3f d = estimate[s].position - truth[s].position;
        last_error[static_cast<size_t>(s)] = std::sqrt(static_cast<double>(d.x * d.x + d.z * d.z));
      }
    };
    observer.finished = [&](int32_t slot, const EpisodeResult& r) {
      out.results.push_back(r);
      out.ate.push_back(r.ate);
      out.final_error.push_back(last_error[static_cast<size_t>(slot)]);
      if (r.steps >= 300) out.ate_long.push_back(r.ate);
    };
    Evaluator evaluator(world, std::move(runs), {}, observer);
    evaluator.tick();  // loads the house, warms the thread pool
    world.resetTimings();
    int64_t steps = 0;
    const double t0 = bench::now();
    while (!evaluator.done() && (budget_s <= 0 || bench::now() - t0 < budget_s))
      steps += evaluator.tick();
    out.steps_per_s = static_cast<double>(steps) / (bench::now() - t0);
    int64_t total_ns = 0, slam_ns = 0;
    for (const StepTiming& t : world.timings()) {
      total_ns += t.total_ns;
      if (t.name == "slam") slam_ns = t.total_ns;
    }
    out.slam_share =
        total_ns > 0 ? static_cast<double>(slam_ns) / static_cast<double>(total_ns) : 0;
    return out;
  };

  for (const float scale : {1.0f, 2.0f})
    for (const OdometryMode odometry :
         {OdometryMode::kTruePose, OdometryMode::kDeadReckoning, OdometryMode::kSlam}) {
      const Outcome o = run(scale, odometry, batch, 0, oracle);
      double success = 0, spl = 0, soft_spl = 0;
      int32_t counted = 0;
      for (const EpisodeResult& r : o.results) {
        if (r.unreachable()) continue;
        success += r.success_cow ? 1 : 0;
        spl += r.spl;
        soft_spl += r.soft_spl;
        ++counted;
      }
      const double n = std::max(1, counted);
      const nlohmann::json line = {{"bench", "slam_quality"},
                                   {"noise_scale", scale},
                                   {"odometry", toString(odometry)},
                                   {"episodes", counted},
                                   {"success", success / n},
                                   {"spl", spl / n},
                                   {"soft_spl", soft_spl / n},
                                   {"ate_median_m", quantile(o.ate, 0.5)},
                                   {"ate_p90_m", quantile(o.ate, 0.9)},
                                   {"long_episodes", o.ate_long.size()},
                                   {"ate_long_median_m", quantile(o.ate_long, 0.5)},
                                   {"steps_per_s", o.steps_per_s},
                                   {"slam_step_share", o.slam_share}};
      std::printf("%s\n", line.dump().c_str());
      std::fflush(stdout);
    }

  if (drift_episodes > 0)
    for (const float scale : {1.0f, 2.0f})
      for (const OdometryMode odometry : {OdometryMode::kDeadReckoning, OdometryMode::kSlam}) {
        const Outcome o =
            run(scale, odometry, batch, 0, blind, static_cast<size_t>(drift_episodes));
        double steps = 0;
        for (const EpisodeResult& r : o.results) steps += r.steps;
        const nlohmann::json line = {
            {"bench", "slam_drift"},
            {"noise_scale", scale},
            {"odometry", toString(odometry)},
            {"episodes", o.results.size()},
            {"mean_steps", steps / static_cast<double>(std::max<size_t>(1, o.results.size()))},
            {"ate_median_m", quantile(o.ate, 0.5)},
            {"ate_p90_m", quantile(o.ate, 0.9)},
            {"final_error_median_m", quantile(o.final_error, 0.5)},
            {"final_error_p90_m", quantile(o.final_error, 0.9)}};
        std::printf("%s\n", line.dump().c_str());
        std::fflush(stdout);
      }

  constexpr int kRounds = 3;
  for (const int32_t slots : cost_batches) {
    std::vector<double> dead, corrected, share;
    for (int round = 0; round < kRounds; ++round) {
      dead.push_back(
          run(1.0f, OdometryMode::kDeadReckoning, slots, seconds, oracle, SIZE_MAX, &many)
              .steps_per_s);
      const Outcome o = run(1.0f, OdometryMode::kSlam, slots, seconds, oracle, SIZE_MAX, &many);
      corrected.push_back(o.steps_per_s);
      share.push_back(o.slam_share);
    }
    const double without = quantile(dead, 0.5), with_slam = quantile(corrected, 0.5);
    const nlohmann::json line = {{"bench", "slam_cost"},
                                 {"batch", slots},
                                 {"steps_per_s_dead_reckoning", without},
                                 {"steps_per_s_slam", with_slam},
                                 {"slam_cost", without > 0 ? 1.0 - with_slam / without : 0.0},
                                 {"slam_step_share", quantile(share, 0.5)}};
    std::printf("%s\n", line.dump().c_str());
    std::fflush(stdout);
  }
  return 0;
}
