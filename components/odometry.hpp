// Where the agent believes it is: dead reckoning from the intended action deltas (it never
// sees kTruePose). Same convention as components/pose.hpp.
#pragma once

#include "components/pose.hpp"

namespace cow {

inline constexpr ColumnKey<Pose> kEstimatedPose{"estimated_pose"};

}  // namespace cow
