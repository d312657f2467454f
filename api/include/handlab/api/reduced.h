#pragma once
// Reduced-sensor mode (SPEC §6): a trained sensor-reduction network attached to a session turns
// frames that carry (at least) its layout's stations into the whole hand: the input joints as
// measured, the others predicted from their exponential maps.
#include <handlab/analysis/network.h>
#include <handlab/analysis/quaternion.h>
#include <handlab/api/jobs.h>
#include <handlab/storage/study.h>

#include <memory>
#include <vector>

namespace handlab::api {

struct ReducedSensorModel {
  storage::Id job_id = 0;
  std::vector<int> inputs, outputs;  // joint indices (kJointTable order)
  std::vector<int> stations;         // 1-based: what the inputs need
  analysis::BasicNetwork<double> net;
};

// The model of a succeeded sensor-reduction job. Throws NotFound for no such job, Conflict for a
// job that is not a finished sensor-reduction with a model.
ReducedSensorModel load_reduced_model(storage::Database& db, storage::Id job_id);
// The model attached to the session, if any.
std::shared_ptr<const ReducedSensorModel> attached_model(storage::Database& db,
                                                         storage::Id session);

// The 15 joint quaternions of each frame (raw: frames × 16 rows, absent stations NaN): inputs
// measured, outputs predicted; a frame missing one of the model's stations is all NaN.
analysis::Quats predict_joints(const ReducedSensorModel& model, const analysis::Quats& raw,
                               const analysis::Boresight& boresight,
                               const analysis::Quat& device_to_source = analysis::identity());

// Predicts a stored trial with the session's model and boresight, and stores the prediction
// (replacing any). False when the session has no model or no complete boresight.
bool store_trial_prediction(storage::Database& db, storage::Id trial);

}  // namespace handlab::api
