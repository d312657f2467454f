#pragma once
// The `joints` use case: a recording in, the joint kinematics of every frame out (SPEC §1–4).
#include <handlab/analysis/kinematics.h>
#include <handlab/api/io/recording_csv.h>

#include <optional>
#include <ostream>
#include <string>
#include <vector>

namespace handlab::api {

struct JointsOptions {
  std::optional<double> filter_hz;  // low-pass cut-off; none = unfiltered
  double rate_hz = 100.0;           // the trials' sample rate, for the filter
  int filter_order = 2;             // SPEC §4
};

struct JointsSummary {
  std::size_t trials = 0;
  std::size_t frames = 0;
  long gimbal_lock_samples = 0;       // Euler samples within 1e-7 rad of yaw = ±90°
  std::vector<std::string> warnings;  // for the user, one line each
};

// The columns of the output, in order.
inline constexpr const char* kJointsCsvHeader =
    "participant,movement,trial,frame,t,joint,qw,qx,qy,qz,rx,ry,rz,roll,yaw,pitch";

// Writes one row per frame and joint: the joint quaternion conj(q_parent) ⊗ q_child of the
// boresighted segments (sign fixed so that w ≥ 0), its exponential map (rad) and Euler XZY angles
// (deg), filtered per trial when options.filter_hz is set (SPEC §4). Everything that can be wrong
// with the input is checked before the first byte is written — the filter design and that every
// trial is longer than the filter's padlen — so an InputError leaves `out` untouched.
JointsSummary write_joints_csv(const io::Recording& recording, const analysis::Boresight& boresight,
                               const JointsOptions& options, const std::string& source,
                               std::ostream& out);

}  // namespace handlab::api
