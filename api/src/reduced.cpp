#include <handlab/analysis/kinematics.h>
#include <handlab/analysis/rotation.h>
#include <handlab/api/errors.h>
#include <handlab/api/joints.h>
#include <handlab/api/reduced.h>
#include <handlab/api/rest.h>

#include <cmath>
#include <limits>

namespace handlab::api {

using analysis::kJoints;
using nlohmann::json;

ReducedSensorModel load_reduced_model(storage::Database& db, storage::Id job_id) {
  const auto job = storage::find_job(db, job_id);
  if (!job) throw NotFound("no job " + std::to_string(job_id));
  if (job->type != "sensor-reduction" || job->status != "succeeded" || !job->result)
    throw Conflict("job " + std::to_string(job_id) + " is not a succeeded sensor-reduction job");
  const json r = json::parse(*job->result);
  ReducedSensorModel m;
  m.job_id = job_id;
  const auto joints = [](const json& names) {
    std::vector<int> out;
    for (const auto& n : names) out.push_back(*analysis::joint_index(n.get<std::string>()));
    return out;
  };
  m.inputs = joints(r.at("input_joints"));
  m.outputs = joints(r.at("predicted_joints"));
  m.stations = r.at("stations").get<std::vector<int>>();
  m.net = analysis::BasicNetwork<double>::from_json(r.at("model"));
  return m;
}

std::shared_ptr<const ReducedSensorModel> attached_model(storage::Database& db,
                                                         storage::Id session) {
  const auto attached = storage::find_session_model(db, session);
  if (!attached) return nullptr;
  return std::make_shared<const ReducedSensorModel>(load_reduced_model(db, attached->job_id));
}

analysis::Quats predict_joints(const ReducedSensorModel& model, const analysis::Quats& raw,
                               const analysis::Boresight& boresight,
                               const analysis::Quat& device_to_source) {
  const Eigen::Index frames = raw.rows() / 16;
  io::TrialSamples samples;
  samples.t.assign(static_cast<std::size_t>(frames), 0.0);
  samples.raw = raw;
  std::vector<bool> usable(static_cast<std::size_t>(frames), true);
  for (Eigen::Index f = 0; f < frames; ++f)
    for (int s = 1; s <= 16; ++s) {
      auto row = samples.raw.row(f * 16 + s - 1);
      if (row.allFinite()) continue;
      row << 1, 0, 0, 0;  // a station not recorded: its joints are not used
      if (std::find(model.stations.begin(), model.stations.end(), s) != model.stations.end())
        usable[static_cast<std::size_t>(f)] = false;
    }
  analysis::Quats q = trial_joints(samples, boresight, std::nullopt, device_to_source).q;
  Eigen::MatrixXd in(frames, 3 * static_cast<Eigen::Index>(model.inputs.size()));
  for (Eigen::Index f = 0; f < frames; ++f)
    for (std::size_t i = 0; i < model.inputs.size(); ++i)
      in.row(f).segment<3>(3 * static_cast<Eigen::Index>(i)) =
          analysis::log(analysis::Quat(q.row(f * kJoints + model.inputs[i]).transpose()))
              .transpose();
  const Eigen::MatrixXd out = model.net.predict(in);
  for (Eigen::Index f = 0; f < frames; ++f) {
    if (!usable[static_cast<std::size_t>(f)]) {
      q.middleRows(f * kJoints, kJoints).setConstant(std::numeric_limits<double>::quiet_NaN());
      continue;
    }
    for (std::size_t o = 0; o < model.outputs.size(); ++o)
      q.row(f * kJoints + model.outputs[o]) =
          analysis::exp(out.row(f).segment<3>(3 * static_cast<Eigen::Index>(o)).transpose())
              .transpose();
  }
  return q;
}

bool store_trial_prediction(storage::Database& db, storage::Id trial) {
  const auto t = storage::find_trial(db, trial);
  if (!t) throw NotFound("no trial " + std::to_string(trial));
  const auto model = attached_model(db, t->session_id);
  const auto boresight = session_boresight(db, t->session_id);
  const auto session = storage::find_session(db, t->session_id);
  if (!model || !boresight || !session) return false;
  const storage::SampleChunk chunk = storage::read_samples(db, trial);
  const auto& c = session->device_to_source;
  const analysis::Quats q = predict_joints(
      *model,
      Eigen::Map<const analysis::Quats>(chunk.quaternions.data(),
                                        static_cast<Eigen::Index>(chunk.frames()) * 16, 4),
      *boresight, analysis::Quat(c[0], c[1], c[2], c[3]).normalized());
  storage::put_trial_prediction(db, trial, model->job_id,
                                std::vector<double>(q.data(), q.data() + q.size()));
  return true;
}

}  // namespace handlab::api
