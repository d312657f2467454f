#include <gtest/gtest.h>
#include <handlab/analysis/quaternion.h>
#include <handlab/analysis/rotation.h>

#include "test_data.h"

namespace handlab::analysis {
namespace {

constexpr double kQuatTol = 1e-12;  // quat_ops.json: exact components, no sign freedom

void expect_quat_near(const Quat& got, const Quat& want, double tol) {
  for (int i = 0; i < 4; ++i) EXPECT_NEAR(got[i], want[i], tol) << "component " << i;
}

TEST(QuatOps, ReferenceVectors) {
  const auto doc = test::load_json("vectors/quat_ops.json");
  ASSERT_FALSE(doc.at("cases").empty());
  for (const auto& c : doc.at("cases")) {
    SCOPED_TRACE(c.dump());
    const Quat a = test::quat(c.at("a")), b = test::quat(c.at("b"));
    expect_quat_near(mul(a, b), test::quat(c.at("mul")), kQuatTol);
    expect_quat_near(conj(a), test::quat(c.at("conj_a")), kQuatTol);
    expect_quat_near(relative(a, b), test::quat(c.at("relative")), kQuatTol);
  }
}

TEST(QuatOps, JointOfASegmentWithItselfIsIdentity) {
  const Quat q = exp(Vec3(0.3, -1.2, 0.7));
  expect_quat_near(canonical(relative(q, q)), identity(), 1e-15);
  expect_quat_near(canonical(relative(-q, q)), identity(), 1e-15);
}

TEST(QuatOps, RotateMatchesSandwichProduct) {
  const Quat q = from_euler_xzy(0.0, 0.0, std::numbers::pi / 2);  // 90° about +Y
  const Vec3 v = rotate(q, Vec3(1.0, 0.0, 0.0));
  EXPECT_NEAR(v[0], 0.0, 1e-15);
  EXPECT_NEAR(v[1], 0.0, 1e-15);
  EXPECT_NEAR(v[2], -1.0, 1e-15);  // +X rotated about +Y by +90° points to −Z
}

TEST(QuatOps, CheckedUnitRenormalisesWithinToleranceAndRejectsBeyond) {
  const Quat q(1.0, 2.0, -3.0, 0.5);
  const Quat unit = q.normalized();
  const auto near = checked_unit(unit * (1.0 + 0.9e-3));
  ASSERT_TRUE(near.has_value());
  expect_quat_near(*near, unit, 1e-15);
  EXPECT_FALSE(checked_unit(unit * (1.0 + 1.1e-3)).has_value());
  EXPECT_FALSE(checked_unit(unit * (1.0 - 1.1e-3)).has_value());
  EXPECT_FALSE(checked_unit(Quat(std::nan(""), 0.0, 0.0, 1.0)).has_value());
  EXPECT_FALSE(checked_unit(Quat::Zero()).has_value());
}

TEST(QuatOps, CanonicalPicksWNonNegativeThenFirstNonZero) {
  expect_quat_near(canonical(Quat(-0.5, 0.5, 0.5, 0.5)), Quat(0.5, -0.5, -0.5, -0.5), 0.0);
  expect_quat_near(canonical(Quat(0.0, -1.0, 0.0, 0.0)), Quat(0.0, 1.0, 0.0, 0.0), 0.0);
  expect_quat_near(canonical(Quat(0.0, 0.0, -0.6, 0.8)), Quat(0.0, 0.0, 0.6, -0.8), 0.0);
}

TEST(QuatOps, ReexpressWithIdentityIsNoOpAndConjugatesOtherwise) {
  const Quat q = exp(Vec3(0.2, 0.1, -0.4));
  expect_quat_near(reexpress(identity(), q), q, 0.0);
  // Device frame with +Z down: 180° about X. A rotation about device +Z is one about source −Z.
  const Quat c(0.0, 1.0, 0.0, 0.0);
  const Vec3 v = log(reexpress(c, exp(Vec3(0.0, 0.0, 0.3))));
  EXPECT_NEAR(v[2], -0.3, 1e-15);
}

}  // namespace
}  // namespace handlab::analysis
