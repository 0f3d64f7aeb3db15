#include "systems/act.hpp"

#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <optional>
#include <vector>

#include "components/action.hpp"
#include "components/actuation.hpp"
#include "components/episode.hpp"
#include "components/pose.hpp"
#include "engine/rng.hpp"
#include "engine/trace.hpp"

namespace cow {
namespace {

// RoboTHOR's LoCoBot-like actuation noise (metres, degrees).
constexpr double kForwardNoiseMean = 0.001;
constexpr double kForwardNoiseStd = 0.005;
constexpr double kMoveYawDriftStdDeg = 0.25;
constexpr double kTurnNoiseStdDeg = 0.5;

// What counts as "the pose changed" for kActionSuccess.
constexpr float kMovedEpsilon = 1e-3f;   // metres
constexpr float kTurnedEpsilon = 1e-4f;  // radians

// Slots per task at the finest: a slot costs about a microsecond (one moveAlongSurface), well
// above the scheduling cost of a task of a few.
constexpr int32_t kGrain = 4;

double degToRadD(double deg) { return deg * (3.14159265358979323846 / 180.0); }

}  // namespace

float wrapYaw(float yaw) {
  constexpr float kTwoPi = 2.0f * kPi;
  // std::remainder is exact (no rounding of its own) and lands in [-pi, pi]; -pi goes to +pi.
  float w = std::remainder(yaw, kTwoPi);
  if (w <= -kPi) w += kTwoPi;
  if (w > kPi) w -= kTwoPi;
  return w;
}

struct ActScratch::Impl {
  std::vector<const NavMesh*> navmeshes;
  // Per thread: one query per navmesh, made on that thread's first step in the scene.
  tbb::enumerable_thread_specific<std::vector<std::optional<NavQuery>>> queries;

  explicit Impl(std::span<const NavMesh* const> meshes)
      : navmeshes(meshes.begin(), meshes.end()),
        queries([n = meshes.size()] { return std::vector<std::optional<NavQuery>>(n); }) {}

  NavQuery& query(size_t scene) {
    std::optional<NavQuery>& q = queries.local()[scene];
    if (!q) q.emplace(*navmeshes[scene]);
    return *q;
  }
};

ActScratch::ActScratch(std::span<const NavMesh* const> navmeshes) { reset(navmeshes); }
ActScratch::~ActScratch() = default;

NavQuery& ActScratch::query(size_t scene) {
  COW_ASSERT(scene < impl_->navmeshes.size());
  return impl_->query(scene);
}

void ActScratch::reset(std::span<const NavMesh* const> navmeshes) {
  for (const NavMesh* mesh : navmeshes) COW_ASSERT(mesh != nullptr);
  impl_ = std::make_unique<Impl>(navmeshes);
}

void addExecutedActionColumn(Table& table) {
  if (table.has(kExecutedAction.name)) return;
  std::span<int32_t> executed = table.add(kExecutedAction);
  std::fill(executed.begin(), executed.end(), kNoAction);
}

void addActColumns(Table& table) {
  if (!table.has(kTruePose.name)) table.add(kTruePose);
  if (!table.has(kAction.name)) table.add(kAction);
  if (!table.has(kActionSuccess.name)) table.add(kActionSuccess);
  if (!table.has(kCollided.name)) table.add(kCollided);
  addExecutedActionColumn(table);
  if (!table.has(kActuationRng.name)) {
    // A zeroed xoshiro state would never leave zero; give every slot a valid (if arbitrary)
    // stream until resetActuationStream seeds it for its episode.
    std::span<Rng> rngs = table.add(kActuationRng);
    for (size_t s = 0; s < rngs.size(); ++s)
      rngs[s] = Rng(0, static_cast<int64_t>(s), rng_streams::kActuation);
  }
}

void resetActuationStream(Table& table, int32_t slot, uint64_t run_seed, int64_t episode_id) {
  table.slot(kActuationRng, slot)[0] = Rng(run_seed, episode_id, rng_streams::kActuation);
  table.slot(kExecutedAction, slot)[0] = kNoAction;
  table.slot(kActionSuccess, slot)[0] = 0;
  table.slot(kCollided, slot)[0] = 0;
}

void actSystem(const Config& config, std::span<const NavMesh* const> navmeshes, ActScratch& scratch,
               Table& table) {
  ActScratch::Impl& impl = scratch.impl();
  COW_ASSERT(navmeshes.size() == impl.navmeshes.size());
  for (size_t i = 0; i < navmeshes.size(); ++i) COW_ASSERT(navmeshes[i] == impl.navmeshes[i]);

  const int32_t capacity = table.capacity();
  const std::span<const int32_t> active =
      table.has(kActive.name) ? table.get(kActive) : std::span<const int32_t>{};
  const std::span<const int32_t> scene_index =
      table.has(kSceneIndex.name) ? table.get(kSceneIndex) : std::span<const int32_t>{};
  const std::span<const int32_t> action = table.get(kAction);
  const std::span<Pose> pose = table.get(kTruePose);
  const std::span<int32_t> executed = table.get(kExecutedAction);
  const std::span<int32_t> success = table.get(kActionSuccess);
  const std::span<int32_t> collided = table.get(kCollided);
  const bool noisy = config.actuation_noise == ActuationNoise::kRobothor;
  const std::span<Rng> rngs = noisy ? table.get(kActuationRng) : std::span<Rng>{};

  const float forward_m = config.actions.forward_m;
  const float turn_rad = degToRad(config.actions.turn_deg);
  const bool slide = config.collision == CollisionMode::kSlide;
  const double scale = config.actuation_noise_scale;
  const double forward_mean = kForwardNoiseMean * scale, forward_std = kForwardNoiseStd * scale;
  const double move_drift_std = degToRadD(kMoveYawDriftStdDeg) * scale;
  const double turn_noise_std = degToRadD(kTurnNoiseStdDeg) * scale;

  tbb::parallel_for(
      tbb::blocked_range<int32_t>(0, capacity, kGrain),
      traced([&](const tbb::blocked_range<int32_t>& r) {
        for (int32_t s = r.begin(); s != r.end(); ++s) {
          if (!active.empty() && active[s] == 0) continue;
          if (action[s] == kNoAction) continue;  // a new episode: nothing chosen yet
          const auto a = static_cast<Action>(action[s]);
          const Pose before = pose[s];
          Pose after = before;
          int32_t hit = 0;
          switch (a) {
            case Action::kMoveForward: {
              float distance = forward_m;
              float drift = 0;
              if (noisy) {
                // Always both draws, so the stream advances alike whether or not it collides.
                distance += static_cast<float>(rngs[s].normal(forward_mean, forward_std));
                drift = static_cast<float>(rngs[s].normal(0.0, move_drift_std));
              }
              const int32_t scene = scene_index.empty() ? 0 : scene_index[s];
              COW_ASSERT(scene >= 0 && static_cast<size_t>(scene) < navmeshes.size());
              NavQuery& query = impl.query(static_cast<size_t>(scene));
              const Vec3f target = before.position + forwardOf(before.yaw) * distance;
              const NavQuery::Move move = query.moveAlongSurface(before.position, target);
              hit = move.collided ? 1 : 0;
              // RoboTHOR's rule: a blocked move leaves the body where it was, drift included.
              if (!move.collided || slide) {
                after.position = move.position;
                after.yaw = wrapYaw(before.yaw + drift);
              }
              break;
            }
            case Action::kTurnLeft:
            case Action::kTurnRight: {
              float turn = a == Action::kTurnLeft ? turn_rad : -turn_rad;
              if (noisy) turn += static_cast<float>(rngs[s].normal(0.0, turn_noise_std));
              after.yaw = wrapYaw(before.yaw + turn);
              break;
            }
            case Action::kStop:
              break;
            default:
              COW_ASSERT(false && "unknown action");
          }
          pose[s] = after;
          executed[s] = action[s];
          collided[s] = hit;
          const bool moved = length(after.position - before.position) > kMovedEpsilon;
          const bool turned = std::abs(wrapYaw(after.yaw - before.yaw)) > kTurnedEpsilon;
          success[s] = moved || turned ? 1 : 0;
        }
      }));
}

}  // namespace cow
