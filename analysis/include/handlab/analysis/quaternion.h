#pragma once
// Unit quaternions in (w, x, y, z) order, Hamilton product (SPEC §2).
//
// We do not use Eigen::Quaterniond: its constructor takes (w, x, y, z) but it stores (x, y, z, w),
// a classic source of silent bugs. A Quat is a plain Eigen::Vector4d whose components are always
// (w, x, y, z), and arrays of quaternions are row-major N x 4 matrices in the same order.
#include <Eigen/Core>
#include <optional>

namespace handlab::analysis {

using Quat = Eigen::Vector4d;  // (w, x, y, z)
using Vec3 = Eigen::Vector3d;
// N quaternions, one per row, (w, x, y, z); contiguous, so a trial's samples are one block.
using Quats = Eigen::Matrix<double, Eigen::Dynamic, 4, Eigen::RowMajor>;
// N 3-vectors, one per row (rotation vectors, Euler triples).
using Vec3s = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;
using RowMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

inline constexpr double kUnitNormTolerance = 1e-3;  // SPEC §2: |‖q‖ − 1| ≤ 1e-3 is renormalised

inline Quat identity() { return {1.0, 0.0, 0.0, 0.0}; }

// Hamilton product q ⊗ p: applies p first, then q (SPEC §2).
inline Quat mul(const Quat& q, const Quat& p) {
  return {q[0] * p[0] - q[1] * p[1] - q[2] * p[2] - q[3] * p[3],
          q[0] * p[1] + q[1] * p[0] + q[2] * p[3] - q[3] * p[2],
          q[0] * p[2] - q[1] * p[3] + q[2] * p[0] + q[3] * p[1],
          q[0] * p[3] + q[1] * p[2] - q[2] * p[1] + q[3] * p[0]};
}

inline Quat conj(const Quat& q) { return {q[0], -q[1], -q[2], -q[3]}; }

// Relative (joint) quaternion conj(parent) ⊗ child: the child's orientation in the parent's
// frame (paper eq. 3).
inline Quat relative(const Quat& parent, const Quat& child) { return mul(conj(parent), child); }

// Rotates v by q: q ⊗ (0, v) ⊗ conj(q). q must be unit.
Vec3 rotate(const Quat& q, const Vec3& v);

// The renormalise-or-reject rule of SPEC §2: a quaternion whose norm is within 1e-3 of 1 comes
// back renormalised; any other (including NaN or infinite components) gives nullopt.
inline std::optional<Quat> checked_unit(const Quat& q) {
  const double n = q.norm();
  if (!(std::abs(n - 1.0) <= kUnitNormTolerance)) return std::nullopt;  // also rejects NaN
  return q / n;
}

// The representative of ±q with w ≥ 0 (x ≥ 0 if w = 0, then y, then z): one sign per rotation.
inline Quat canonical(const Quat& q) {
  for (int i = 0; i < 4; ++i) {
    if (q[i] > 0.0) return q;
    if (q[i] < 0.0) return -q;
  }
  return q;
}

// Re-expresses a rotation given in the device frame in the source frame of SPEC §1:
// C ⊗ q ⊗ conj(C), with C the fixed rotation from the device frame to the source frame.
inline Quat reexpress(const Quat& c, const Quat& q) { return mul(mul(c, q), conj(c)); }

}  // namespace handlab::analysis
