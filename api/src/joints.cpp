#include <handlab/analysis/rotation.h>
#include <handlab/api/errors.h>
#include <handlab/api/io/csv.h>
#include <handlab/api/joints.h>
#include <handlab/api/rest.h>

#include <algorithm>
#include <cmath>
#include <numbers>

namespace handlab::api {
namespace {

using analysis::kJoints;
constexpr double kDeg = 180.0 / std::numbers::pi;
// Output precision: 1e-10 absolute, ten times tighter than SPEC §9's 1e-9.
constexpr int kDecimals = 10;
constexpr std::size_t kFlushBytes = 1 << 20;

// The median frame interval implied by `t`, as a rate; nullopt when it cannot be told.
std::optional<double> rate_from_timestamps(const std::vector<double>& t) {
  if (t.size() < 3) return std::nullopt;
  std::vector<double> dt(t.size() - 1);
  for (std::size_t i = 0; i + 1 < t.size(); ++i) dt[i] = t[i + 1] - t[i];
  std::nth_element(dt.begin(), dt.begin() + static_cast<std::ptrdiff_t>(dt.size() / 2), dt.end());
  const double median = dt[dt.size() / 2];
  return median > 0.0 ? std::optional(1.0 / median) : std::nullopt;
}

}  // namespace

std::optional<analysis::Iir> joints_filter(const JointsOptions& options) {
  if (!options.filter_hz) return std::nullopt;
  if (!(options.rate_hz > 0.0) || !std::isfinite(options.rate_hz))
    throw InputError("options", 0, "rate", "the sample rate must be positive");
  try {
    return analysis::butterworth_lowpass(options.filter_order, *options.filter_hz, options.rate_hz);
  } catch (const std::invalid_argument& e) {
    throw InputError("options", 0, "filter-hz", e.what());
  }
}

void check_filter_length(const std::optional<analysis::Iir>& filter, const io::TrialId& trial,
                         std::int64_t frames, const std::string& source, std::size_t line) {
  if (filter && frames <= static_cast<std::int64_t>(filter->padlen()))
    throw InputError(source, line, "frame",
                     io::describe(trial) + " has " + std::to_string(frames) +
                         " frames; filtering needs more than " + std::to_string(filter->padlen()));
}

std::optional<analysis::Iir> joints_filter(const io::Recording& recording,
                                           const JointsOptions& options,
                                           const std::string& source) {
  const std::optional<analysis::Iir> filter = joints_filter(options);
  for (const auto& trial : recording.trials)
    check_filter_length(filter, trial.id, trial.frames(), source, trial.first_line);
  return filter;
}

TrialJoints trial_joints(const io::TrialSamples& trial, const analysis::Boresight& boresight,
                         const std::optional<analysis::Iir>& filter,
                         const analysis::Quat& device_to_source) {
  TrialJoints j;
  analysis::joint_quaternions(trial.raw, boresight, j.q);
  if (device_to_source != analysis::identity())  // SPEC §1
    for (Eigen::Index i = 0; i < j.q.rows(); ++i)
      j.q.row(i) =
          analysis::canonical(analysis::reexpress(device_to_source, j.q.row(i).transpose()))
              .transpose();
  if (filter) analysis::filter_joint_quaternions(*filter, j.q);
  analysis::log(j.q, j.rotvec);
  j.gimbal_lock_samples = analysis::euler_xzy(j.q, j.euler);
  return j;
}

figures::HandSize session_hand(storage::Database& db, storage::Id session) {
  figures::HandSize size;
  const auto s = storage::find_session(db, session);
  const auto p = s ? storage::find_participant(db, s->participant_id) : std::nullopt;
  if (p) {
    size.length_cm = p->hand_length_cm.value_or(size.length_cm);
    size.breadth_cm = p->hand_breadth_cm.value_or(size.breadth_cm);
  }
  return size;
}

double session_rate_hz(storage::Database& db, storage::Id session) {
  const auto s = storage::find_session(db, session);
  if (!s) throw NotFound("no session " + std::to_string(session));
  const auto protocol = storage::find_protocol(db, s->protocol_id);
  return nlohmann::json::parse(protocol->document).value("rate_hz", 100.0);
}

// The session's boresight when both stages exist (SPEC §3: only then is it complete).
std::optional<analysis::Boresight> session_boresight(storage::Database& db, storage::Id session) {
  const auto stage1 = storage::latest_boresight(db, session, 1);
  const auto stage2 = storage::latest_boresight(db, session, 2);
  if (!stage1 || !stage2) return std::nullopt;
  analysis::Boresight b;
  for (int s = 0; s < analysis::kStations; ++s) {
    const auto& from = analysis::in_boresight_stage(2, s + 1) ? *stage2 : *stage1;
    b[static_cast<std::size_t>(s)] =
        analysis::Quat(from.quaternions[static_cast<std::size_t>(s) * 4],
                       from.quaternions[static_cast<std::size_t>(s) * 4 + 1],
                       from.quaternions[static_cast<std::size_t>(s) * 4 + 2],
                       from.quaternions[static_cast<std::size_t>(s) * 4 + 3]);
  }
  return b;
}

std::array<std::vector<double>, analysis::kDisplayDofs> display_dofs_deg(
    const analysis::Vec3s& euler) {
  const Eigen::Index frames = euler.rows() / kJoints;
  std::array<std::vector<double>, analysis::kDisplayDofs> out;
  for (std::size_t d = 0; d < out.size(); ++d) {
    const auto& dof = analysis::kDisplayDofTable[d];
    out[d].resize(static_cast<std::size_t>(frames));
    for (Eigen::Index f = 0; f < frames; ++f)  // columns roll, yaw, pitch = EulerAxis order
      out[d][static_cast<std::size_t>(f)] =
          euler(f * kJoints + dof.joint, static_cast<int>(dof.axis)) * kDeg;
  }
  return out;
}

bool write_trial_joints_csv(const io::TrialSamples& trial, const analysis::Boresight& boresight,
                            const std::optional<analysis::Iir>& filter,
                            const JointsOptions& options, JointsSummary& summary,
                            const std::function<bool(std::string_view)>& write) {
  if (const auto rate = rate_from_timestamps(trial.t);
      options.filter_hz && rate && std::abs(*rate - options.rate_hz) > 0.01 * options.rate_hz)
    summary.warnings.push_back(io::describe(trial.id) + ": timestamps imply " +
                               std::to_string(*rate) + " Hz but the filter assumes " +
                               std::to_string(options.rate_hz) + " Hz (set --rate)");
  const TrialJoints tj = trial_joints(trial, boresight, filter, options.device_to_source);
  summary.gimbal_lock_samples += tj.gimbal_lock_samples;

  std::string buf;
  buf.reserve(kFlushBytes + 4096);
  const std::string prefix =
      trial.id.participant + "," + trial.id.movement + "," + std::to_string(trial.id.trial) + ",";
  for (Eigen::Index f = 0; f < trial.frames(); ++f) {
    for (int j = 0; j < kJoints; ++j) {
      const Eigen::Index r = f * kJoints + j;
      buf += prefix;
      buf += std::to_string(f);
      buf += ',';
      io::append_fixed(buf, trial.t[static_cast<std::size_t>(f)], 6);
      buf += ',';
      buf += analysis::kJointTable[static_cast<std::size_t>(j)].name;
      for (int k = 0; k < 4; ++k) {
        buf += ',';
        io::append_fixed(buf, tj.q(r, k), kDecimals);
      }
      for (int k = 0; k < 3; ++k) {
        buf += ',';
        io::append_fixed(buf, tj.rotvec(r, k), kDecimals);
      }
      for (int k = 0; k < 3; ++k) {
        buf += ',';
        io::append_fixed(buf, tj.euler(r, k) * kDeg, kDecimals);
      }
      buf += '\n';
    }
    if (buf.size() >= kFlushBytes) {
      if (!write(buf)) return false;
      buf.clear();
    }
  }
  summary.frames += static_cast<std::size_t>(trial.frames());
  ++summary.trials;
  return buf.empty() || write(buf);
}

JointsSummary write_joints_csv(const io::Recording& recording, const analysis::Boresight& boresight,
                               const JointsOptions& options, const std::string& source,
                               std::ostream& out) {
  JointsSummary summary;
  const std::optional<analysis::Iir> filter = joints_filter(recording, options, source);
  out << kJointsCsvHeader << '\n';
  const auto to_out = [&out](std::string_view piece) {
    out.write(piece.data(), static_cast<std::streamsize>(piece.size()));
    return static_cast<bool>(out);
  };
  for (const auto& trial : recording.trials)
    if (!write_trial_joints_csv(trial, boresight, filter, options, summary, to_out)) break;
  if (summary.gimbal_lock_samples > 0)
    summary.warnings.push_back(std::to_string(summary.gimbal_lock_samples) +
                               " joint samples are within 1e-7 rad of gimbal lock (yaw = ±90°): "
                               "their roll/pitch split is scipy's convention (pitch = 0)");
  return summary;
}

}  // namespace handlab::api
