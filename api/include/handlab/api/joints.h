#pragma once
// The `joints` use case: a recording in, the joint kinematics of every frame out (SPEC §1–4).
#include <handlab/analysis/kinematics.h>
#include <handlab/api/figures/figure.h>
#include <handlab/api/io/recording_csv.h>
#include <handlab/storage/study.h>

#include <functional>
#include <nlohmann/json.hpp>
#include <optional>
#include <ostream>
#include <string>
#include <string_view>
#include <vector>

namespace handlab::api {

struct JointsOptions {
  std::optional<double> filter_hz;  // low-pass cut-off; none = unfiltered
  double rate_hz = 100.0;           // the trials' sample rate, for the filter
  int filter_order = 2;             // SPEC §4
  // C, the session's rotation from the device frame to the source frame of SPEC §1: joints are
  // re-expressed as C ⊗ q ⊗ conj(C).
  analysis::Quat device_to_source = analysis::identity();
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

// The joints of one trial: quaternions conj(q_parent) ⊗ q_child of the boresighted segments
// (w ≥ 0), their exponential maps (rad) and Euler XZY angles (rad), frames × 15 rows each,
// filtered when a filter is given (SPEC §4).
struct TrialJoints {
  analysis::Quats q;
  analysis::Vec3s rotvec;
  analysis::Vec3s euler;  // (roll, yaw, pitch)
  long gimbal_lock_samples = 0;
};

// Everything that can be wrong with the input, checked before any work: the filter design, and
// that every trial is longer than the filter's padlen. Returns the filter, if any.
std::optional<analysis::Iir> joints_filter(const io::Recording& recording,
                                           const JointsOptions& options, const std::string& source);
// The same in parts, for trials read later: the filter design (InputError), and that a trial of
// `frames` frames is long enough for it (InputError at `line` of `source`).
std::optional<analysis::Iir> joints_filter(const JointsOptions& options);
void check_filter_length(const std::optional<analysis::Iir>& filter, const io::TrialId& trial,
                         std::int64_t frames, const std::string& source, std::size_t line);

TrialJoints trial_joints(const io::TrialSamples& trial, const analysis::Boresight& boresight,
                         const std::optional<analysis::Iir>& filter,
                         const analysis::Quat& device_to_source = analysis::identity());

// The 21 display DoF (SPEC §1) of Euler rows (frames × 15 joints, (roll, yaw, pitch) in rad), in
// degrees: out[d][frame], d in kDisplayDofTable order.
std::array<std::vector<double>, analysis::kDisplayDofs> display_dofs_deg(
    const analysis::Vec3s& euler);

// The sample rate of a session's recordings: its protocol's rate_hz. Throws NotFound for no such
// session.
double session_rate_hz(storage::Database& db, storage::Id session);

// A stored session's boresight (SPEC §3), when both stages have been captured.
std::optional<analysis::Boresight> session_boresight(storage::Database& db, storage::Id session);

// The size to draw a session's hand at: its participant's measured hand length and breadth,
// the nominal hand's where they were not measured.
figures::HandSize session_hand(storage::Database& db, storage::Id session);

// Writes one row per frame and joint: the TrialJoints of each trial, Euler angles in degrees.
// The input is checked (joints_filter) before the first byte is written, so an InputError leaves
// `out` untouched.
JointsSummary write_joints_csv(const io::Recording& recording, const analysis::Boresight& boresight,
                               const JointsOptions& options, const std::string& source,
                               std::ostream& out);

// The rows of write_joints_csv for one trial (checked by check_filter_length), without the header,
// in pieces of about 1 MB to `write`, adding to `summary`; false when `write` said stop.
bool write_trial_joints_csv(const io::TrialSamples& trial, const analysis::Boresight& boresight,
                            const std::optional<analysis::Iir>& filter,
                            const JointsOptions& options, JointsSummary& summary,
                            const std::function<bool(std::string_view)>& write);

// ---- the same over stored sessions (stored_joints.cpp) ----

// A session's accepted trials (export.h: accepted_trials) in id order, with what their joints
// need; made by session_joints, which checks everything first (the filter, each trial's length),
// so an answer that starts goes through.
struct SessionJoints {
  storage::Id session = 0;
  std::string participant;  // its code
  std::vector<storage::Trial> trials;
  std::optional<analysis::Boresight> boresight;  // none: raw orientations (identity)
  std::optional<analysis::Iir> filter;
  JointsOptions options;
};
SessionJoints session_joints(storage::Database& db, storage::Id session,
                             std::optional<double> filter_hz);
// Writes them a trial at a time, read and computed in turn: CSV (kJointsCsvHeader), or JSON of
// answers.schema.json#/definitions/joints (the 21 display DoF in degrees and, in reduced-sensor
// mode, the predicted ones). `write` returning false stops it.
void write_session_joints_csv(storage::Database& db, const SessionJoints& j,
                              const std::function<bool(std::string_view)>& write);
void write_session_joints_json(storage::Database& db, const SessionJoints& j,
                               const std::function<bool(std::string_view)>& write);

// A trial for replay: per frame the 21 DoF (deg) and the hand's joint positions (cm), measured
// and, in reduced-sensor mode, predicted. (answers: motion)
nlohmann::json trial_motion(storage::Database& db, storage::Id trial,
                            std::optional<double> filter_hz);

// A trial's stored samples, with the session's boresight applied (SPEC §3) when `boresighted`
// (Conflict when the session has no complete one).
storage::SampleChunk stored_samples(storage::Database& db, storage::Id trial, bool boresighted);

}  // namespace handlab::api
