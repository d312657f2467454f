#include <handlab/analysis/average.h>
#include <handlab/analysis/kinematics.h>
#include <handlab/analysis/rotation.h>

#include <stdexcept>
#include <string>

namespace handlab::analysis {

Boresight identity_boresight() {
  Boresight b;
  b.fill(identity());
  return b;
}

// SPEC §3: b_s = Markley mean of station s over the still window.
Boresight boresight_from_window(const Quats& window) {
  if (window.rows() == 0 || window.rows() % kStations != 0)
    throw std::invalid_argument("boresight: the window must hold whole frames of 16 stations");
  const Eigen::Index frames = window.rows() / kStations;
  Boresight b;
  Quats column(frames, 4);
  for (int s = 0; s < kStations; ++s) {
    for (Eigen::Index f = 0; f < frames; ++f) column.row(f) = window.row(f * kStations + s);
    const auto mean = markley_mean(column);
    if (!mean)
      throw std::invalid_argument("boresight: station " + std::to_string(s + 1) +
                                  " has no unique mean over the window");
    b[static_cast<std::size_t>(s)] = *mean;
  }
  return b;
}

void joint_quaternions(const Quats& raw, const Boresight& b, Quats& out) {
  if (raw.rows() % kStations != 0)
    throw std::invalid_argument("joint_quaternions: raw rows must be whole frames of 16 stations");
  const Eigen::Index frames = raw.rows() / kStations;
  out.resize(frames * kJoints, 4);
  Boresight inverse;
  for (std::size_t s = 0; s < b.size(); ++s) inverse[s] = conj(b[s]);
  std::array<Quat, kStations> segment;
  for (Eigen::Index f = 0; f < frames; ++f) {
    for (int s = 0; s < kStations; ++s)  // SPEC §3: q_seg = q_s ⊗ conj(b_s)
      segment[static_cast<std::size_t>(s)] =
          mul(raw.row(f * kStations + s).transpose().normalized(),
              inverse[static_cast<std::size_t>(s)]);
    for (int j = 0; j < kJoints; ++j) {  // eq. 3
      const Joint& joint = kJointTable[static_cast<std::size_t>(j)];
      out.row(f * kJoints + j) =
          canonical(relative(segment[static_cast<std::size_t>(joint.parent - 1)],
                             segment[static_cast<std::size_t>(joint.child - 1)]))
              .transpose();
    }
  }
}

// SPEC §4: filter the exponential maps per component, map back with exp.
void filter_joint_quaternions(const Iir& f, Quats& joints) {
  if (joints.rows() % kJoints != 0)
    throw std::invalid_argument("filter_joint_quaternions: rows must be whole frames of 15 joints");
  Vec3s v;
  log(joints, v);
  // v is (frames·15) × 3 row-major: the same bytes as a frames × 45 row-major matrix.
  Eigen::Map<RowMatrix> columns(v.data(), joints.rows() / kJoints, 3 * kJoints);
  filtfilt(f, columns);
  exp(v, joints);
  for (Eigen::Index i = 0; i < joints.rows(); ++i)
    joints.row(i) = canonical(joints.row(i).transpose()).transpose();
}

}  // namespace handlab::analysis
