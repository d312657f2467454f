#pragma once
// From raw sensor quaternions to joint kinematics: boresight (SPEC §3), relative joint
// quaternions (§2), exponential maps and their zero-lag filtering (§4).
#include <handlab/analysis/filter.h>
#include <handlab/analysis/hand_model.h>
#include <handlab/analysis/quaternion.h>

#include <array>

namespace handlab::analysis {

// One boresight quaternion b_s per station (index = station − 1); identity means no boresight.
using Boresight = std::array<Quat, kStations>;
Boresight identity_boresight();

// Boresight capture: b_s = Markley mean of station s over a still window. `window` holds
// n_frames × 16 rows, frame-major (row f·16 + s−1). Throws std::invalid_argument when a station
// has no unique mean (empty window or a degenerate spread).
Boresight boresight_from_window(const Quats& window);

// One stage of the two-stage boresight (SPEC §3; in_boresight_stage): the Markley mean of each
// of the stage's stations over a still window (the others identity), and how far (degrees) each
// moved from its mean (NaN for the others). Throws std::invalid_argument saying which station
// has no unique mean, or moved more than max_motion_deg (hold still and capture again).
struct StageBoresight {
  Boresight b;
  std::array<double, kStations> moved_deg;
};
StageBoresight boresight_stage_from_window(const Quats& window, int stage, double max_motion_deg);

// Joint quaternions of a trial. raw: n_frames × 16 rows, frame-major, raw sensor orientations as
// recorded (near-unit, checked on input; renormalised here, SPEC §2). The segment orientation is
// q_s ⊗ conj(b_s) (SPEC §3), the joint
// conj(q_parent) ⊗ q_child (eq. 3) in kJointTable order. out: n_frames × 15 rows, frame-major,
// each flipped to w ≥ 0 (SPEC: sign fixed for output).
void joint_quaternions(const Quats& raw, const Boresight& b, Quats& out);

// Joint quaternions → exponential maps → filtfilt per component → exp (SPEC §4).
// joints: n_frames × 15 rows as from joint_quaternions; replaced by the filtered quaternions
// (w ≥ 0). Throws std::invalid_argument when n_frames ≤ padlen.
void filter_joint_quaternions(const Iir& f, Quats& joints);

}  // namespace handlab::analysis
