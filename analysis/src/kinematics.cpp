#include <handlab/analysis/average.h>
#include <handlab/analysis/kinematics.h>
#include <handlab/analysis/rotation.h>

#include <cmath>
#include <numbers>
#include <stdexcept>
#include <string>

namespace handlab::analysis {

Boresight identity_boresight() {
  Boresight b;
  b.fill(identity());
  return b;
}

namespace {

// Frames of a window of whole 16-station frames.
Eigen::Index window_frames(const Quats& window) {
  if (window.rows() == 0 || window.rows() % kStations != 0)
    throw std::invalid_argument("boresight: the window must hold whole frames of 16 stations");
  return window.rows() / kStations;
}

// Station s's samples of the window, into `column`; their Markley mean.
Quat station_mean(const Quats& window, int s, Quats& column) {
  const Eigen::Index frames = window.rows() / kStations;
  column.resize(frames, 4);
  for (Eigen::Index f = 0; f < frames; ++f) column.row(f) = window.row(f * kStations + s);
  const auto mean = markley_mean(column);
  if (!mean)
    throw std::invalid_argument("boresight: station " + std::to_string(s + 1) +
                                " has no unique mean over the window");
  return *mean;
}

}  // namespace

// SPEC §3: b_s = Markley mean of station s over the still window.
Boresight boresight_from_window(const Quats& window) {
  window_frames(window);
  Boresight b;
  Quats column;
  for (int s = 0; s < kStations; ++s)
    b[static_cast<std::size_t>(s)] = station_mean(window, s, column);
  return b;
}

StageBoresight boresight_stage_from_window(const Quats& window, int stage, double max_motion_deg) {
  window_frames(window);
  StageBoresight out{identity_boresight(), {}};
  out.moved_deg.fill(std::nan(""));
  Quats column;
  for (int s = 0; s < kStations; ++s) {
    if (!in_boresight_stage(stage, s + 1)) continue;
    const Quat mean = station_mean(window, s, column);
    const double moved = max_deviation(column, mean) * 180.0 / std::numbers::pi;
    out.moved_deg[static_cast<std::size_t>(s)] = moved;
    if (moved > max_motion_deg)
      throw std::invalid_argument("station " + std::to_string(s + 1) + " moved " +
                                  std::to_string(moved) + " deg during the window (at most " +
                                  std::to_string(max_motion_deg) +
                                  " allowed): hold still and capture again");
    out.b[static_cast<std::size_t>(s)] = mean;
  }
  return out;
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
