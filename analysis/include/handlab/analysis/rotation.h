#pragma once
// Exponential/logarithm maps, Euler XZY angles and angular distance (SPEC §2).
// All angles are in radians here; degrees are a presentation concern of the callers.
#include <handlab/analysis/quaternion.h>

namespace handlab::analysis {

// Rotation vector v = θ·axis of a unit quaternion, θ ∈ [0, π]: q is first flipped to w ≥ 0, so
// q and −q give the same v (scipy Rotation.as_rotvec). At θ = π exactly (w = 0) v and −v are the
// same rotation and either may come back. Small angles use the series form (θ ≤ 1e-3).
Vec3 log(const Quat& q);

// Inverse of log: (cos(θ/2), sin(θ/2)·v/θ) with θ = |v| (scipy Rotation.from_rotvec); series
// form near θ = 0. Never sign-flipped: |v| > π gives w < 0.
Quat exp(const Vec3& v);

// θ(q, p) = |log(conj(q) ⊗ p)| in [0, π] (SPEC §2).
double angle_between(const Quat& q, const Quat& p);

// Intrinsic X–Z′–Y″ angles: R = Rx(roll)·Rz(yaw)·Ry(pitch) (scipy as_euler('XZY')).
// roll, pitch ∈ (−π, π], yaw ∈ [−π/2, π/2]. Within kGimbalLockTolerance of yaw = ±π/2 the split
// of roll and pitch is not unique: pitch is set to 0, roll takes the rest (scipy's choice), and
// gimbal_lock is set so the caller can flag the sample.
struct EulerXZY {
  double roll = 0.0;   // about X: rotation
  double yaw = 0.0;    // about Z′: abduction (+ towards the thumb side)
  double pitch = 0.0;  // about Y″: flexion (+ towards the palm)
  bool gimbal_lock = false;
};
inline constexpr double kGimbalLockTolerance = 1e-7;  // rad, as scipy's as_euler

EulerXZY euler_xzy(const Quat& q);
Quat from_euler_xzy(double roll, double yaw, double pitch);

// Array forms: one row in, one row out; out is resized. No per-sample allocation.
void log(const Quats& q, Vec3s& out);
void exp(const Vec3s& v, Quats& out);
// Euler rows are (roll, yaw, pitch) in radians; returns the number of gimbal-lock samples and,
// when `locked` is given, marks them (resized to q.rows()).
long euler_xzy(const Quats& q, Vec3s& out, std::vector<bool>* locked = nullptr);

}  // namespace handlab::analysis
