#pragma once
// Kinematic state of one device in Cartesian space, shared by the trajectory generator, the
// estimators and the receive-side predictor. Plain fixed-size Eigen types: real-time safe.

#include <Eigen/Core>

namespace telementor::predictor {

using Vec3 = Eigen::Vector3d;

/// Names of the kinematic state indices, per axis.
enum StateIndex : int { kPosition = 0, kVelocity = 1, kAcceleration = 2, kJerk = 3 };

/// One device's kinematic state in Cartesian space (device frame), per axis.
struct MotionState {
  Vec3 position_mm = Vec3::Zero();
  Vec3 velocity_mm_s = Vec3::Zero();
  Vec3 acceleration_mm_s2 = Vec3::Zero();
  Vec3 jerk_mm_s3 = Vec3::Zero();
};

}  // namespace telementor::predictor
