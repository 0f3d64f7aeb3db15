// Where the agent believes it is: dead reckoning from the intended action deltas (it never
// sees kTruePose). Same convention as components/pose.hpp.
#pragma once

#include "components/pose.hpp"

namespace cow {

inline constexpr ColumnKey<Pose> kEstimatedPose{"estimated_pose"};
// The intended deltas alone, integrated from the start whatever corrects kEstimatedPose (slam,
// the true pose): what dead reckoning would believe, kept to show the drift a correction
// removed.
inline constexpr ColumnKey<Pose> kDeadReckonedPose{"dead_reckoned_pose"};

}  // namespace cow
