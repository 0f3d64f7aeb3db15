#include "systems/odometry.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "components/action.hpp"
#include "components/actuation.hpp"
#include "components/episode.hpp"
#include "components/odometry.hpp"
#include "engine/trace.hpp"
#include "systems/act.hpp"

namespace cow {

void addOdometryColumns(Table& table) {
  if (!table.has(kEstimatedPose.name)) table.add(kEstimatedPose);
  if (!table.has(kDeadReckonedPose.name)) table.add(kDeadReckonedPose);
  if (!table.has(kActionFailed.name)) table.add(kActionFailed);
  addExecutedActionColumn(table);
}

void resetOdometry(Table& table, int32_t slot, const Pose& start) {
  table.slot(kEstimatedPose, slot)[0] = Pose{start.position, wrapYaw(start.yaw)};
  table.slot(kDeadReckonedPose, slot)[0] = Pose{start.position, wrapYaw(start.yaw)};
  table.slot(kExecutedAction, slot)[0] = kNoAction;
}

void odometrySystem(const Config& config, Table& table) {
  const std::span<const int32_t> active =
      table.has(kActive.name) ? table.get(kActive) : std::span<const int32_t>{};
  const std::span<const int32_t> executed = table.get(kExecutedAction);
  const std::span<const int32_t> failed = table.get(kActionFailed);
  const std::span<Pose> estimate = table.get(kEstimatedPose);
  const std::span<Pose> dead_reckoned = table.get(kDeadReckonedPose);
  const bool true_pose = config.odometry == OdometryMode::kTruePose;
  const std::span<const Pose> truth =
      true_pose ? std::span<const Pose>(table.get(kTruePose)) : std::span<const Pose>();
  const float forward_m = config.actions.forward_m;
  const float turn_rad = degToRad(config.actions.turn_deg);
  const auto integrate = [&](Pose& e, Action action) {
    switch (action) {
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
  };

  // A few flops per slot: large chunks keep the scheduling cost below the work.
  tbb::parallel_for(tbb::blocked_range<int32_t>(0, table.capacity(), 256),
                    traced([&](const tbb::blocked_range<int32_t>& r) {
                      for (int32_t s = r.begin(); s != r.end(); ++s) {
                        if (!active.empty() && active[s] == 0) continue;
                        if (true_pose) estimate[s] = truth[s];
                        if (failed[s] != 0) continue;
                        const auto action = static_cast<Action>(executed[s]);
                        integrate(dead_reckoned[s], action);
                        if (!true_pose) integrate(estimate[s], action);
                      }
                    }));
}

}  // namespace cow
