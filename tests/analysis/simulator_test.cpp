#include <gtest/gtest.h>
#include <handlab/analysis/kinematics.h>
#include <handlab/analysis/random.h>
#include <handlab/analysis/rotation.h>
#include <handlab/analysis/simulator.h>

namespace handlab::analysis {
namespace {

constexpr double kDegPerRad = 180.0 / std::numbers::pi;

Posture random_posture(std::uint64_t seed) {
  Random rng(seed);
  Posture p;
  for (auto& d : p) d = rng.uniform(-60.0, 80.0);
  return p;
}

Quats as_frame(const std::array<Quat, kStations>& q) {
  Quats m(kStations, 4);
  for (int s = 0; s < kStations; ++s) m.row(s) = q[static_cast<std::size_t>(s)].transpose();
  return m;
}

// Euler angles (deg) of the display DoFs from joint quaternions (frames × 15 rows), frame f.
Posture measured(const Quats& joints, Eigen::Index f = 0) {
  Posture p;
  for (std::size_t d = 0; d < p.size(); ++d) {
    const DisplayDof& dof = kDisplayDofTable[d];
    const EulerXZY e = euler_xzy(joints.row(f * kJoints + dof.joint).transpose());
    const double v[3] = {e.roll, e.yaw, e.pitch};
    p[d] = v[static_cast<int>(dof.axis)] * kDegPerRad;
  }
  return p;
}

TEST(Simulator, ForwardKinematicsInvertsExactlyForAnyPlacement) {
  SimulatorSettings s;
  for (std::uint64_t seed = 1; seed <= 20; ++seed) {
    const Posture truth = random_posture(seed);
    const Quat placement = simulated_participant(seed, s).placement;
    Quats joints;
    joint_quaternions(as_frame(segment_orientations(truth, placement)), identity_boresight(),
                      joints);
    const Posture got = measured(joints);
    for (std::size_t d = 0; d < truth.size(); ++d)
      EXPECT_NEAR(got[d], truth[d], 1e-9) << kDisplayDofTable[d].name << " seed " << seed;
    // The DoFs that are not displayed (e.g. PIP abduction) stay zero.
    const EulerXZY pip = euler_xzy(joints.row(4).transpose());  // I_PIP
    EXPECT_NEAR(pip.roll, 0.0, 1e-12);
    EXPECT_NEAR(pip.yaw, 0.0, 1e-12);
  }
}

TEST(Simulator, BoresightRecoversJointsAboutSourceAxes) {
  SimulatorSettings s;
  s.noise_deg = 0.0;
  s.flip_probability = 0.0;
  SimulatedParticipant who = simulated_participant(7, s);
  who.tremor_deg = 0.0;
  const Posture zero{};
  const auto still = sensor_frame(zero, who, s, 0.0, 1, 0);  // the boresight pose
  const Boresight b = boresight_from_window(as_frame(still));
  const Posture target = random_posture(8);
  const auto frame = sensor_frame(target, who, s, 10.0, 1, 1);  // holding, after the move
  Quats joints;
  joint_quaternions(as_frame(frame), b, joints);
  // Joint axes are the source axes at the boresight pose: the measured joint is the true one
  // conjugated by the hand placement, the same rotation angle.
  const auto truth = joint_rotations(posture_at(target, who, s, 10.0));
  for (int j = 0; j < kJoints; ++j) {
    const Quat got = joints.row(j).transpose();
    const Quat want = reexpress(who.placement, truth[static_cast<std::size_t>(j)]);
    EXPECT_LE(std::min((got - want).cwiseAbs().maxCoeff(), (got + want).cwiseAbs().maxCoeff()),
              1e-12)
        << kJointTable[static_cast<std::size_t>(j)].name;
  }
}

TEST(Simulator, MinimumJerkProfile) {
  EXPECT_EQ(minimum_jerk(0.0), 0.0);
  EXPECT_EQ(minimum_jerk(1.0), 1.0);
  EXPECT_NEAR(minimum_jerk(0.5), 0.5, 1e-15);
  EXPECT_EQ(minimum_jerk(-1.0), 0.0);
  EXPECT_EQ(minimum_jerk(2.0), 1.0);
  const double h = 1e-6;
  EXPECT_NEAR((minimum_jerk(h) - minimum_jerk(0.0)) / h, 0.0, 1e-6);  // starts at rest
  EXPECT_NEAR((minimum_jerk(1.0) - minimum_jerk(1.0 - h)) / h, 0.0, 1e-6);
  for (double x = 0.0; x < 1.0; x += 0.01) EXPECT_LE(minimum_jerk(x), minimum_jerk(x + 0.01));
}

TEST(Simulator, TrialsStartFlatAndHoldTheTarget) {
  SimulatorSettings s;
  const SimulatedParticipant who = simulated_participant(3, s);
  const Posture target = default_target(42);
  EXPECT_EQ(posture_at(target, who, s, 0.0), Posture{});
  const Posture held = posture_at(target, who, s, s.move_s + 1.0);
  for (std::size_t d = 0; d < held.size(); ++d)
    EXPECT_NEAR(held[d], who.target_scale * target[d] + who.offset[d], 1e-12);
  EXPECT_EQ(default_target(42), target);  // deterministic per movement
  EXPECT_NE(default_target(43), target);
}

TEST(Simulator, FramesAreDeterministicNoisyAndSignFlippedAsConfigured) {
  SimulatorSettings s;
  s.noise_deg = 0.5;
  s.flip_probability = 0.3;
  s.variation = 0.0;
  const SimulatedParticipant who = simulated_participant(5, s);
  const Posture target = default_target(1);
  EXPECT_EQ(sensor_frame(target, who, s, 2.0, 9, 17), sensor_frame(target, who, s, 2.0, 9, 17));

  SimulatorSettings clean = s;
  clean.noise_deg = 0.0;
  clean.flip_probability = 0.0;
  double sum_sq = 0.0;
  long flips = 0, n = 0;
  for (std::uint64_t f = 0; f < 2000; ++f) {
    const auto noisy = sensor_frame(target, who, s, 2.0, 9, f);
    const auto exact = sensor_frame(target, who, clean, 2.0, 9, f);
    for (int st = 0; st < kStations; ++st, ++n) {
      const double a = angle_between(noisy[st], exact[st]) * kDegPerRad;
      sum_sq += a * a;
      flips += noisy[st].dot(exact[st]) < 0.0;
    }
  }
  EXPECT_NEAR(std::sqrt(sum_sq / static_cast<double>(n)), s.noise_deg, 0.05 * s.noise_deg);
  const double rate = static_cast<double>(flips) / static_cast<double>(n);
  EXPECT_NEAR(rate, s.flip_probability, 4.0 * std::sqrt(0.3 * 0.7 / static_cast<double>(n)));
}

TEST(Simulator, FilteredPipelineRecoversTheHeldPosture) {
  SimulatorSettings s;
  s.placement_deg = 0.0;  // the reference box aligns the hand with the source axes
  const SimulatedParticipant who = simulated_participant(11, s);
  Quats window(100 * kStations, 4);
  for (int f = 0; f < 100; ++f)
    window.middleRows(f * kStations, kStations) =
        as_frame(sensor_frame(Posture{}, who, s, 0.0, 2, static_cast<std::uint64_t>(f)));
  const Boresight b = boresight_from_window(window);

  const Posture target = default_target(7);
  Quats raw(500 * kStations, 4);
  for (int f = 0; f < 500; ++f)
    raw.middleRows(f * kStations, kStations) =
        as_frame(sensor_frame(target, who, s, f / 100.0, 3, static_cast<std::uint64_t>(f)));
  Quats joints;
  joint_quaternions(raw, b, joints);
  filter_joint_quaternions(butterworth_lowpass(2, 5.0, 100.0), joints);
  const Posture truth = posture_at(target, who, s, 4.0);
  const Posture got = measured(joints, 400);
  for (std::size_t d = 0; d < truth.size(); ++d)
    EXPECT_NEAR(got[d], truth[d], 0.6) << kDisplayDofTable[d].name;  // tremor 0.2° + noise
}

}  // namespace
}  // namespace handlab::analysis
