#pragma once
// Reduced-sensor mode (SPEC §6): a trained sensor-reduction network attached to a session turns
// frames that carry (at least) its layout's stations into the whole hand: its input joints, and
// the others predicted from their exponential maps.
//
// The network learnt from joints low-passed as SPEC §4 says (its job's filter_hz, zero phase), so
// its inputs are filtered the same way before it sees them. A stored trial is filtered exactly so
// (filtfilt). Live frames come one at a time and a zero-phase filter needs the future, so live
// inputs go through the causal stand-in: the same Butterworth run forward twice (CausalFilter),
// which has filtfilt's magnitude response and, in place of its zero phase, a delay — about 89 ms
// at 5 Hz — reported with each frame. The live predicted hand (inputs and outputs alike) shows
// the posture of that long ago.
#include <handlab/analysis/filter.h>
#include <handlab/analysis/network.h>
#include <handlab/analysis/quaternion.h>
#include <handlab/api/jobs.h>
#include <handlab/storage/study.h>

#include <memory>
#include <optional>
#include <vector>

namespace handlab::api {

struct ReducedSensorModel {
  storage::Id job_id = 0;
  std::vector<int> inputs, outputs;  // joint indices (kJointTable order)
  std::vector<int> stations;         // 1-based: what the inputs need
  std::optional<double> filter_hz;   // the training joints' low-pass cut-off; none = unfiltered
  analysis::BasicNetwork<double> net;
};

// The model of a succeeded sensor-reduction job. Throws NotFound for no such job, Conflict for a
// job that is not a finished sensor-reduction with a model.
ReducedSensorModel load_reduced_model(storage::Database& db, storage::Id job_id);
// The model attached to the session, if any.
std::shared_ptr<const ReducedSensorModel> attached_model(storage::Database& db,
                                                         storage::Id session);

// The 15 joint quaternions of each frame of a trial (raw: frames × 16 rows, absent stations
// NaN) at rate_hz: inputs filtered as in training, outputs predicted from them. A frame missing
// one of the model's stations is all NaN, and the filter runs over each stretch between such
// frames on its own (a stretch too short for it is NaN too). Throws std::invalid_argument when
// the trial is too short for the filter (SPEC §4) or the rate cannot have it.
analysis::Quats predict_joints(const ReducedSensorModel& model, const analysis::Quats& raw,
                               double rate_hz, const analysis::Boresight& boresight,
                               const analysis::Quat& device_to_source = analysis::identity());

// The same for frames that arrive one at a time at rate_hz: inputs filtered causally.
class LivePredictor {
 public:
  LivePredictor(std::shared_ptr<const ReducedSensorModel> model, double rate_hz);
  // One frame (16 × 4, absent stations NaN) at device time t_s: its 15 joints when it carries
  // the model's stations, predicted when `predict` (else only the filter advances). A frame
  // without them restarts the filter, as do a gap of more than kGapS, time going back, and
  // reset() (a new boresight). A restarted filter starts in the steady state of its first frame.
  std::optional<analysis::Quats> frame(const analysis::Quats& raw, double t_s,
                                       const analysis::Boresight& boresight,
                                       const analysis::Quat& device_to_source, bool predict);
  void reset();
  static constexpr double kGapS = 0.1;
  // How long ago the posture of the predicted hand was measured (a slow movement's lag).
  double delay_s() const { return delay_s_; }

 private:
  std::shared_ptr<const ReducedSensorModel> model_;
  std::optional<analysis::CausalFilter> filter_;
  double delay_s_ = 0.0;
  std::optional<double> last_s_;
};

// Predicts a stored trial with the session's model and boresight, and stores the prediction
// (replacing any). False when the session has no model or no complete boresight, or the trial is
// too short for the model's filter.
bool store_trial_prediction(storage::Database& db, storage::Id trial);

}  // namespace handlab::api
