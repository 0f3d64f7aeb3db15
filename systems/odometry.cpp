#include "systems/odometry.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "components/action.hpp"
#include "components/actuation.hpp"
#include "components/episode.hpp"
#include "components/odometry.hpp"
#include "systems/act.hpp"

namespace cow {

void addOdometryColumns(Table& table) {
  if (!table.has(kEstimatedPose.name)) table.add(kEstimatedPose);
  if (!table.has(kActionFailed.name)) table.add(kActionFailed);
  addExecutedActionColumn(table);
}

void resetOdometry(Table& table, int32_t slot, const Pose& start) {
  table.slot(kEstimatedPose, slot)[0] = Pose{start.position, wrapYaw(start.yaw)};
  table.slot(kExecutedAction, slot)[0] = kNoAction;
}

void odometrySystem(const Config& config, Table& table) {
  const std::span<const int32_t> active =
      table.has(kActive.name) ? table.get(kActive) : std::span<const int32_t>{};
  const std::span<const int32_t> executed = table.get(kExecutedAction);
  const std::span<const int32_t> failed = table.get(kActionFailed);
  const std::span<Pose> estimate = table.get(kEstimatedPose);
  if (config.odometry == OdometryMode::kTruePose) {
    const std::span<const Pose> truth = table.get(kTruePose);
    for (int32_t s = 0; s < table.capacity(); ++s)
      if (active.empty() || active[s] != 0) estimate[s] = truth[s];
    return;
  }
  const float forward_m = config.actions.forward_m;
  const float turn_rad = degToRad(config.actions.turn_deg);

  // A few flops per slot: large chunks keep the scheduling cost below the work.
  tbb::parallel_for(tbb::blocked_range<int32_t>(0, table.capacity(), 256),
                    [&](const tbb::blocked_range<int32_t>& r) {
                      for (int32_t s = r.begin(); s != r.end(); ++s) {
                        if (!active.empty() && active[s] == 0) continue;
                        if (failed[s] != 0) continue;
                        Pose& e = estimate[s];
                        switch (static_cast<Action>(executed[s])) {
                          case Action::kMoveForward:
                            e.position = e.position + forwardOf(e.yaw) * forward_m;
                            break;
                          case Action::kTurnLeft:
                            e.yaw = wrapYaw(e.yaw + turn_rad);
                            break;
                          case Action::kTurnRight:
                            e.yaw = wrapYaw(e.yaw - turn_rad);
                            break;
                          default:  // STOP or kNoAction
                            break;
                        }
                      }
                    });
}

}  // namespace cow
