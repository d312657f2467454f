#include <gtest/gtest.h>
#include <handlab/analysis/kinematics.h>
#include <handlab/analysis/random.h>
#include <handlab/analysis/rotation.h>

#include "test_data.h"

namespace handlab::analysis {
namespace {

Quats random_frames(int frames, std::uint64_t seed) {
  Random rng(seed);
  const auto n = [](Random& r) { return r.normal(); };
  Quats q(frames * kStations, 4);
  for (Eigen::Index i = 0; i < q.rows(); ++i)
    q.row(i) = Quat(n(rng), n(rng), n(rng), n(rng)).normalized().transpose();
  return q;
}

TEST(HandModel, TablesFollowSpec) {
  for (int s = 0; s < kStations; ++s) EXPECT_EQ(kStationTable[s].number, s + 1);
  for (const Joint& j : kJointTable) {  // every joint's child is a distinct station
    EXPECT_GE(j.parent, 1);
    EXPECT_LE(j.child, kStations);
    EXPECT_NE(j.parent, j.child);
  }
  EXPECT_EQ(joint_index("T_CMC"), 0);
  EXPECT_EQ(joint_index("L_DIP"), 14);
  EXPECT_FALSE(joint_index("nope").has_value());
  int flexions = 0;
  for (const DisplayDof& d : kDisplayDofTable) {
    const std::string_view joint = kJointTable[d.joint].name;
    EXPECT_EQ(d.name.substr(0, joint.size()), joint);
    flexions += d.axis == EulerAxis::pitch;
  }
  EXPECT_EQ(flexions, 15);  // every joint has a flexion DoF
  EXPECT_TRUE(in_boresight_stage(1, 1));
  EXPECT_TRUE(in_boresight_stage(2, 3));
  EXPECT_FALSE(in_boresight_stage(1, 4));
}

TEST(Kinematics, BoresightPoseGivesIdentityJoints) {
  // A still window in an arbitrary pose: every sensor's boresight is its own orientation, so
  // every joint in that pose is the identity.
  const Quats pose = random_frames(1, 11);
  Quats window(5 * kStations, 4);
  for (int f = 0; f < 5; ++f)
    window.middleRows(f * kStations, kStations) = (f % 2 ? 1.0 : -1.0) * pose;  // sign-flipped
  const Boresight b = boresight_from_window(window);
  Quats joints;
  joint_quaternions(pose, b, joints);
  ASSERT_EQ(joints.rows(), kJoints);
  for (Eigen::Index j = 0; j < joints.rows(); ++j)
    EXPECT_LE((joints.row(j).transpose() - identity()).cwiseAbs().maxCoeff(), 1e-14) << j;
}

TEST(Kinematics, JointIsRelativeRotationOfBoresightedSegments) {
  const Quats raw = random_frames(3, 12);
  const Quats bq = random_frames(1, 13);
  Boresight b;
  for (int s = 0; s < kStations; ++s) b[s] = bq.row(s).transpose();
  Quats joints;
  joint_quaternions(raw, b, joints);
  ASSERT_EQ(joints.rows(), 3 * kJoints);
  for (int f = 0; f < 3; ++f) {
    for (int j = 0; j < kJoints; ++j) {
      const Joint& jt = kJointTable[j];
      const Quat parent =
          mul(raw.row(f * kStations + jt.parent - 1).transpose(), conj(b[jt.parent - 1]));
      const Quat child =
          mul(raw.row(f * kStations + jt.child - 1).transpose(), conj(b[jt.child - 1]));
      const Quat got = joints.row(f * kJoints + j).transpose();
      EXPECT_GE(got[0], 0.0);
      EXPECT_LE((got - canonical(mul(conj(parent), child))).cwiseAbs().maxCoeff(), 1e-15);
    }
  }
}

TEST(Kinematics, NearUnitRawQuaternionsAreRenormalised) {
  const Quats raw = random_frames(1, 16);
  Quats joints, scaled_joints;
  joint_quaternions(raw, identity_boresight(), joints);
  joint_quaternions(raw * 1.0009, identity_boresight(), scaled_joints);
  EXPECT_LE((joints - scaled_joints).cwiseAbs().maxCoeff(), 1e-15);
}

TEST(Kinematics, IdentityBoresightLeavesSegmentsRaw) {
  const Quats raw = random_frames(2, 14);
  Quats joints;
  joint_quaternions(raw, identity_boresight(), joints);
  const Quat want = canonical(relative(raw.row(kStations + 2).transpose(),
                                       raw.row(kStations + 3).transpose()));  // T_IP, frame 1
  EXPECT_LE((joints.row(kJoints + 2).transpose() - want).cwiseAbs().maxCoeff(), 1e-15);
}

TEST(Kinematics, FilteringAConstantPostureLeavesItUnchanged) {
  const Quats pose = random_frames(1, 15);
  Quats joints;
  joint_quaternions(pose, identity_boresight(), joints);
  Quats trial(20 * kJoints, 4);
  for (int f = 0; f < 20; ++f) trial.middleRows(f * kJoints, kJoints) = joints;
  Quats filtered = trial;
  filter_joint_quaternions(butterworth_lowpass(2, 5.0, 100.0), filtered);
  EXPECT_LE((filtered - trial).cwiseAbs().maxCoeff(), 1e-12);
}

TEST(Kinematics, TooShortTrialIsRejected) {
  Quats joints = Quats::Zero(9 * kJoints, 4);
  joints.col(0).setOnes();
  EXPECT_THROW(filter_joint_quaternions(butterworth_lowpass(2, 5.0, 100.0), joints),
               std::invalid_argument);
}

}  // namespace
}  // namespace handlab::analysis
