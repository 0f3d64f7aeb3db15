// The odometry system: dead reckoning of kEstimatedPose from the actions the agent *meant* to
// take (it never reads kTruePose), so noise and slides make it drift from the truth.
#pragma once

#include <cstdint>

#include "components/pose.hpp"
#include "engine/config.hpp"
#include "engine/table.hpp"

namespace cow {

// Adds kEstimatedPose, kDeadReckonedPose and, when missing, kExecutedAction and kActionFailed.
void addOdometryColumns(Table& table);

// Starts a slot's episode at `start` (the start pose the agent is told; both estimates), with no
// executed action yet (kExecutedAction = kNoAction), so the previous episode's last action is not
// integrated.
void resetOdometry(Table& table, int32_t slot, const Pose& start);

// For every active slot (kActive; absent: all), composes kEstimatedPose and kDeadReckonedPose
// with the intended delta of kExecutedAction: MOVE_FORWARD config.actions.forward_m along the
// estimated heading, TURN_LEFT / TURN_RIGHT +/- config.actions.turn_deg (yaw kept in (-pi, pi]);
// nothing for STOP, kNoAction, or when failure_check set kActionFailed. Run after failure_check,
// once per tick. With config.odometry true-pose kEstimatedPose is a copy of kTruePose instead (the
// upper bound); with slam the slam system corrects it afterwards (systems/slam.hpp).
// kDeadReckonedPose is never corrected.
void odometrySystem(const Config& config, Table& table);

}  // namespace cow
