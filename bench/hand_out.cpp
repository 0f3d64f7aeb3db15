// Rank 0's hand-out capacity: run under `mpirun -np N`, every other rank is a no-op worker that
// takes chunks through the real protocol (dist/mpi_peers.hpp) and sends back, for each episode,
// a result line at once. Rank 0 coordinates only, doing what cow eval does with each line: it
// parses it and appends it to an episodes.jsonl, flushed. What it serves per second bounds the
// ranks one coordinator can feed: ranks = capacity / (episodes/s of one rank).
//
//   mpirun -np 3 --oversubscribe build/bench/bench_hand_out [episodes] [batch] [log file]
//
// One JSON line from rank 0.
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "dist/mpi_peers.hpp"
#include "io/episodes.hpp"

int main(int argc, char** argv) {
  const int64_t episodes = argc > 1 ? std::atoll(argv[1]) : 100000;
  const int32_t batch = argc > 2 ? std::atoi(argv[2]) : 64;
  const cow::dist::MpiSession session;
  cow::dist::MpiPeers peers(session);
  if (session.size() < 2) {
    std::fprintf(stderr, "bench_hand_out: run it under mpirun -np 2 or more\n");
    return 2;
  }
  // A result line as cow eval writes it.
  cow::EpisodeResult result;
  result.episode_id = "robothor-like_val_0003_ep_00017";
  result.scene = "robothor-like/val/3";
  result.category = "HousePlant";
  result.success_cow = result.success_habitat = true;
  result.spl = 0.8071f, result.soft_spl = 0.7939f, result.distance_to_goal = 0.0417f;
  result.steps = 57, result.path_length = 9.25f, result.geodesic_start = 7.466f;
  result.action_success_rate = 0.9824f, result.stopped = true;
  if (peers.writer()) {
    // 30 episodes a house, as in the built-in benchmark.
    std::vector<int64_t> todo(static_cast<size_t>(episodes));
    std::vector<int32_t> houses(todo.size());
    for (int64_t i = 0; i < episodes; ++i) {
      todo[static_cast<size_t>(i)] = i;
      houses[static_cast<size_t>(i)] = static_cast<int32_t>(i / 30);
    }
    int64_t received = 0;
    cow::EpisodeLog log(argc > 3 ? argv[3] : "/tmp/bench_hand_out.jsonl");
    const auto t0 = std::chrono::steady_clock::now();
    peers.serve(todo, houses, [&](const std::string& line) {
      log.write(cow::parseJsonLine(line, "bench"));
      ++received;
    });
    peers.finish("", 0);
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    std::printf(
        "{\"bench\": \"hand_out\", \"ranks\": %d, \"workers\": %d, \"batch\": %d, "
        "\"episodes\": %lld, \"received\": %lld, \"seconds\": %.3f, \"episodes_per_s\": %.0f}\n",
        session.size(), session.size() - 1, batch, static_cast<long long>(episodes),
        static_cast<long long>(received), s, static_cast<double>(received) / s);
    return received == episodes ? 0 : 1;
  }
  for (std::vector<int64_t> ids; !(ids = peers.take(batch)).empty();)
    for (const int64_t id : ids) {
      result.index = id;
      peers.send(cow::toJsonLine(result));
    }
  peers.finish("", 0);
  return 0;
}
