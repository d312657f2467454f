#include <gtest/gtest.h>
#include <handlab/analysis/random.h>
#include <handlab/analysis/rotation.h>

#include "test_data.h"

namespace handlab::analysis {
namespace {

// Same rotation up to the q/−q sign.
double quat_distance_up_to_sign(const Quat& a, const Quat& b) {
  return std::min((a - b).cwiseAbs().maxCoeff(), (a + b).cwiseAbs().maxCoeff());
}

TEST(LogExp, LogReferenceVectors) {
  const auto doc = test::load_json("vectors/log_exp.json");
  const double tol = doc.at("tolerance").at("default").get<double>();
  const double tol_pi = doc.at("tolerance").at("angle_near_pi").get<double>();
  ASSERT_FALSE(doc.at("cases").at("log").empty());
  for (const auto& c : doc.at("cases").at("log")) {
    SCOPED_TRACE(c.dump());
    const Vec3 want = test::vec3(c.at("log"));
    const double angle = c.at("angle").get<double>();
    const double t = angle > std::numbers::pi - 1e-3 ? tol_pi : tol;  // the stated looser bound
    const Vec3 got = log(test::quat(c.at("q")));
    if (c.at("sign_ambiguous").get<bool>()) {
      EXPECT_LE(std::min((got - want).norm(), (got + want).norm()), t);
    } else {
      EXPECT_LE((got - want).cwiseAbs().maxCoeff(), t);
    }
    EXPECT_NEAR(got.norm(), angle, t);
    // q and −q are one rotation: same rotation vector.
    const Vec3 neg = log(-test::quat(c.at("q")));
    if (!c.at("sign_ambiguous").get<bool>()) {
      EXPECT_LE((neg - got).cwiseAbs().maxCoeff(), 1e-15);
    }
  }
}

TEST(LogExp, ExpReferenceVectors) {
  const auto doc = test::load_json("vectors/log_exp.json");
  const double tol = doc.at("tolerance").at("default").get<double>();
  const double tol_pi = doc.at("tolerance").at("angle_near_pi").get<double>();
  ASSERT_FALSE(doc.at("cases").at("exp").empty());
  for (const auto& c : doc.at("cases").at("exp")) {
    SCOPED_TRACE(c.dump());
    const Vec3 v = test::vec3(c.at("v"));
    const Quat q = exp(v);
    EXPECT_LE((q - test::quat(c.at("exp"))).cwiseAbs().maxCoeff(), tol);
    const Vec3 back = log(q);
    const Vec3 want = test::vec3(c.at("log_of_exp"));
    const double t = std::abs(v.norm() - std::numbers::pi) < 1e-3 ? tol_pi : tol;
    if (std::abs(q[0]) < 1e-15) {  // θ = π: v and −v are the same rotation
      EXPECT_LE(std::min((back - want).norm(), (back + want).norm()), t);
    } else {
      EXPECT_LE((back - want).cwiseAbs().maxCoeff(), t);
    }
  }
}

TEST(LogExp, ExpOfLogIsIdentityUpToSign) {
  Random rng(42);
  const auto n = [](Random& r) { return r.normal(); };
  for (int i = 0; i < 2000; ++i) {
    const Quat q = Quat(n(rng), n(rng), n(rng), n(rng)).normalized();
    EXPECT_LE(quat_distance_up_to_sign(exp(log(q)), q), 1e-14) << q.transpose();
  }
  // Near-identity rotations, across the series/closed-form boundary at 1e-3 rad.
  for (double a : {0.0, 1e-12, 1e-8, 1e-5, 9.999e-4, 1e-3, 1.0001e-3, 1e-2}) {
    const Vec3 v = a * Vec3(0.6, -0.0, 0.8);
    EXPECT_LE((log(exp(v)) - v).norm(), 1e-17 + 1e-15 * a) << a;
  }
}

TEST(LogExp, AngleBetweenIsTheNormOfTheRelativeLog) {
  Random rng(7);
  const auto n = [](Random& r) { return r.normal(); };
  for (int i = 0; i < 500; ++i) {
    const Quat q = Quat(n(rng), n(rng), n(rng), n(rng)).normalized();
    const Quat p = Quat(n(rng), n(rng), n(rng), n(rng)).normalized();
    EXPECT_NEAR(angle_between(q, p), log(mul(conj(q), p)).norm(), 1e-12);
    EXPECT_NEAR(angle_between(q, p), angle_between(p, -q), 1e-15);
  }
  EXPECT_EQ(angle_between(identity(), identity()), 0.0);
}

TEST(EulerXzy, ReferenceVectors) {
  const auto doc = test::load_json("vectors/euler_xzy.json");
  const double tol = doc.at("tolerance").at("default_rad").get<double>();
  const double tol_near = doc.at("tolerance").at("near_gimbal_rad").get<double>();
  int locked_cases = 0;
  ASSERT_FALSE(doc.at("cases").empty());
  for (const auto& c : doc.at("cases")) {
    SCOPED_TRACE(c.dump());
    const Quat q = test::quat(c.at("q"));
    const Vec3 want = test::vec3(c.at("euler_rad"));
    for (const Quat& s : {q, Quat(-q)}) {  // q and −q give the same angles
      const EulerXZY e = euler_xzy(s);
      EXPECT_EQ(e.gimbal_lock, c.at("gimbal_lock").get<bool>());
      if (c.at("gimbal_lock").get<bool>()) {
        EXPECT_EQ(e.pitch, 0.0);
        EXPECT_LE(quat_distance_up_to_sign(from_euler_xzy(e.roll, e.yaw, e.pitch), q), tol);
      } else {
        const double t = c.at("near_gimbal").get<bool>() ? tol_near : tol;
        EXPECT_NEAR(e.roll, want[0], t);
        EXPECT_NEAR(e.yaw, want[1], t);
        EXPECT_NEAR(e.pitch, want[2], t);
      }
    }
    locked_cases += c.at("gimbal_lock").get<bool>();
  }
  EXPECT_GT(locked_cases, 0);
}

TEST(EulerXzy, RoundTripAwayFromGimbalLock) {
  Random rng(3);
  const auto full = [](Random& r) { return r.uniform(-std::numbers::pi + 1e-9, std::numbers::pi); };
  const auto half = [](Random& r) {
    return r.uniform(-std::numbers::pi / 2 + 1e-3, std::numbers::pi / 2 - 1e-3);
  };
  for (int i = 0; i < 2000; ++i) {
    const double roll = full(rng), yaw = half(rng), pitch = full(rng);
    const EulerXZY e = euler_xzy(from_euler_xzy(roll, yaw, pitch));
    EXPECT_FALSE(e.gimbal_lock);
    EXPECT_NEAR(e.roll, roll, 1e-11);
    EXPECT_NEAR(e.yaw, yaw, 1e-11);
    EXPECT_NEAR(e.pitch, pitch, 1e-11);
  }
}

TEST(EulerXzy, SignConventionsOfSpec) {
  // Flexion (fingertip towards the palm, −Z) is positive pitch: +Y rotation takes +X to −Z.
  const EulerXZY flex = euler_xzy(exp(Vec3(0.0, 0.5, 0.0)));
  EXPECT_NEAR(flex.pitch, 0.5, 1e-15);
  // Abduction towards the thumb side (+Y) is positive yaw: +Z rotation takes +X to +Y.
  const EulerXZY abd = euler_xzy(exp(Vec3(0.0, 0.0, 0.3)));
  EXPECT_NEAR(abd.yaw, 0.3, 1e-15);
  // Angles are in (−π, π]: a half turn about X is +π, never −π.
  EXPECT_EQ(euler_xzy(Quat(0.0, -1.0, 0.0, 0.0)).roll, std::numbers::pi);
}

TEST(EulerXzy, ArrayFormCountsAndMarksGimbalLock) {
  Quats q(3, 4);
  q.row(0) = identity().transpose();
  q.row(1) = from_euler_xzy(0.2, std::numbers::pi / 2, 0.1).transpose();
  q.row(2) = from_euler_xzy(0.2, 0.3, 0.1).transpose();
  Vec3s out;
  std::vector<bool> locked;
  EXPECT_EQ(euler_xzy(q, out, &locked), 1);
  EXPECT_EQ(locked, (std::vector<bool>{false, true, false}));
  EXPECT_NEAR(out(2, 0), 0.2, 1e-15);
  EXPECT_NEAR(out(2, 1), 0.3, 1e-15);
  EXPECT_NEAR(out(2, 2), 0.1, 1e-15);
}

}  // namespace
}  // namespace handlab::analysis
