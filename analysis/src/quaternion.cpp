#include <handlab/analysis/quaternion.h>

namespace handlab::analysis {

Vec3 rotate(const Quat& q, const Vec3& v) {
  const Quat r = mul(mul(q, Quat(0.0, v[0], v[1], v[2])), conj(q));
  return {r[1], r[2], r[3]};
}

}  // namespace handlab::analysis
