#include <handlab/analysis/rotation.h>

#include <cmath>
#include <numbers>

namespace handlab::analysis {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kSmallAngle = 1e-3;  // series below this angle, as scipy's Rotation

// (−π, π]: atan2 gives −π for a −0 numerator; that is the same angle as π.
double half_open(double a) { return a <= -kPi ? a + 2.0 * kPi : a; }

}  // namespace

// SPEC §2; equals scipy Rotation.as_rotvec (1.10): θ = 2·atan2(|xyz|, w) with w ≥ 0,
// scale θ/sin(θ/2), or its Taylor series 2 + θ²/12 + 7θ⁴/2880 for θ ≤ 1e-3.
Vec3 log(const Quat& q) {
  const double s = q[0] < 0.0 ? -1.0 : 1.0;
  const Vec3 xyz(s * q[1], s * q[2], s * q[3]);
  const double angle = 2.0 * std::atan2(xyz.norm(), s * q[0]);
  const double a2 = angle * angle;
  const double scale = angle <= kSmallAngle ? 2.0 + a2 / 12.0 + 7.0 * a2 * a2 / 2880.0
                                            : angle / std::sin(angle / 2.0);
  return scale * xyz;
}

// SPEC §2; equals scipy Rotation.from_rotvec: sin(θ/2)/θ, or 1/2 − θ²/48 + θ⁴/3840 for θ ≤ 1e-3.
Quat exp(const Vec3& v) {
  const double angle = v.norm();
  const double a2 = angle * angle;
  const double scale =
      angle <= kSmallAngle ? 0.5 - a2 / 48.0 + a2 * a2 / 3840.0 : std::sin(angle / 2.0) / angle;
  return {std::cos(angle / 2.0), scale * v[0], scale * v[1], scale * v[2]};
}

// θ = |log(conj(q) ⊗ p)| = 2·atan2(|vec(r)|, |w(r)|), accurate at both θ → 0 and θ → π.
double angle_between(const Quat& q, const Quat& p) {
  const Quat r = mul(conj(q), p);
  return 2.0 * std::atan2(r.tail<3>().norm(), std::abs(r[0]));
}

// R = Rx(a)·Rz(b)·Ry(c) has R01 = −sin b, (R00, R02) = cos b·(cos c, sin c),
// (R11, R21) = cos b·(cos a, sin a). At sin b = ±1: (R10, R20) = (cos(a ∓ c), sin(a ∓ c))·(±1).
EulerXZY euler_xzy(const Quat& qin) {
  const Quat q = qin / qin.norm();
  const double w = q[0], x = q[1], y = q[2], z = q[3];
  const double r00 = 1.0 - 2.0 * (y * y + z * z);
  const double r01 = 2.0 * (x * y - w * z);
  const double r02 = 2.0 * (x * z + w * y);
  const double r11 = 1.0 - 2.0 * (x * x + z * z);
  const double r21 = 2.0 * (y * z + w * x);

  EulerXZY e;
  e.yaw = std::atan2(-r01, std::hypot(r00, r02));
  if (std::abs(std::abs(e.yaw) - kPi / 2.0) <= kGimbalLockTolerance) {
    const double r10 = 2.0 * (x * y + w * z);
    const double r20 = 2.0 * (x * z - w * y);
    e.gimbal_lock = true;
    e.pitch = 0.0;
    e.roll = half_open(e.yaw > 0.0 ? std::atan2(r20, r10) : std::atan2(-r20, -r10));
    return e;
  }
  e.roll = half_open(std::atan2(r21, r11));
  e.pitch = half_open(std::atan2(r02, r00));
  return e;
}

Quat from_euler_xzy(double roll, double yaw, double pitch) {
  const Quat qx(std::cos(roll / 2.0), std::sin(roll / 2.0), 0.0, 0.0);
  const Quat qz(std::cos(yaw / 2.0), 0.0, 0.0, std::sin(yaw / 2.0));
  const Quat qy(std::cos(pitch / 2.0), 0.0, std::sin(pitch / 2.0), 0.0);
  return mul(mul(qx, qz), qy);
}

void log(const Quats& q, Vec3s& out) {
  out.resize(q.rows(), 3);
  for (Eigen::Index i = 0; i < q.rows(); ++i) out.row(i) = log(Quat(q.row(i))).transpose();
}

void exp(const Vec3s& v, Quats& out) {
  out.resize(v.rows(), 4);
  for (Eigen::Index i = 0; i < v.rows(); ++i) out.row(i) = exp(Vec3(v.row(i))).transpose();
}

long euler_xzy(const Quats& q, Vec3s& out, std::vector<bool>* locked) {
  out.resize(q.rows(), 3);
  if (locked) locked->assign(static_cast<std::size_t>(q.rows()), false);
  long n_locked = 0;
  for (Eigen::Index i = 0; i < q.rows(); ++i) {
    const EulerXZY e = euler_xzy(Quat(q.row(i)));
    out.row(i) << e.roll, e.yaw, e.pitch;
    if (e.gimbal_lock) {
      ++n_locked;
      if (locked) (*locked)[static_cast<std::size_t>(i)] = true;
    }
  }
  return n_locked;
}

}  // namespace handlab::analysis
