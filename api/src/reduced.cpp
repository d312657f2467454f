#include <handlab/analysis/filter.h>
#include <handlab/analysis/kinematics.h>
#include <handlab/analysis/rotation.h>
#include <handlab/api/errors.h>
#include <handlab/api/joints.h>
#include <handlab/api/network_json.h>
#include <handlab/api/reduced.h>
#include <handlab/api/rest.h>
#include <handlab/storage/analysis.h>

#include <cmath>
#include <limits>

namespace handlab::api {

using analysis::kJoints;
using nlohmann::json;

ReducedSensorModel load_reduced_model(storage::Database& db, storage::Id job_id) {
  const auto job = storage::find_job(db, job_id);
  if (!job) throw NotFound("no job " + std::to_string(job_id));
  if (job->type != "sensor-reduction" || job->status != storage::JobStatus::succeeded ||
      !job->result)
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
  const json& f = r.at("params").at("filter_hz");
  if (!f.is_null()) m.filter_hz = f.get<double>();
  m.net = network_from_json<double>(r.at("model"));
  return m;
}

std::shared_ptr<const ReducedSensorModel> attached_model(storage::Database& db,
                                                         storage::Id session) {
  const auto attached = storage::find_session_model(db, session);
  if (!attached) return nullptr;
  return std::make_shared<const ReducedSensorModel>(load_reduced_model(db, attached->job_id));
}

namespace {

// The joints of raw's frames, with `usable` false for a frame missing one of the model's stations
// (a station not recorded counts as identity: its joints are not used).
analysis::Quats measured_joints(const ReducedSensorModel& model, const analysis::Quats& raw,
                                const analysis::Boresight& boresight,
                                const analysis::Quat& device_to_source, std::vector<bool>& usable) {
  const Eigen::Index frames = raw.rows() / 16;
  io::TrialSamples samples;
  samples.t.assign(static_cast<std::size_t>(frames), 0.0);
  samples.raw = raw;
  usable.assign(static_cast<std::size_t>(frames), true);
  for (Eigen::Index f = 0; f < frames; ++f)
    for (int s = 1; s <= 16; ++s) {
      auto row = samples.raw.row(f * 16 + s - 1);
      if (row.allFinite()) continue;
      row << 1, 0, 0, 0;
      if (std::find(model.stations.begin(), model.stations.end(), s) != model.stations.end())
        usable[static_cast<std::size_t>(f)] = false;
    }
  return trial_joints(samples, boresight, std::nullopt, device_to_source).q;
}

// The exponential maps of the model's input joints: frames × 3·inputs.
analysis::RowMatrix input_maps(const ReducedSensorModel& model, const analysis::Quats& q) {
  const Eigen::Index frames = q.rows() / kJoints;
  analysis::RowMatrix in(frames, 3 * static_cast<Eigen::Index>(model.inputs.size()));
  for (Eigen::Index f = 0; f < frames; ++f)
    for (std::size_t i = 0; i < model.inputs.size(); ++i)
      in.row(f).segment<3>(3 * static_cast<Eigen::Index>(i)) =
          analysis::log(analysis::Quat(q.row(f * kJoints + model.inputs[i]).transpose()))
              .transpose();
  return in;
}

// Replaces q's input joints by the (filtered) maps `in` and its outputs by the network's
// prediction from them; frames not usable become NaN. The network gets the filtered maps as
// they are; training gave it log(canonical(exp(map))), the same but for rotations near 180°.
void complete(const ReducedSensorModel& model, const analysis::RowMatrix& in,
              const std::vector<bool>& usable, analysis::Quats& q) {
  const Eigen::MatrixXd out = model.net.predict(in);
  const auto put = [&q](Eigen::Index f, int joint, const Eigen::Vector3d& v) {
    q.row(f * kJoints + joint) = analysis::canonical(analysis::exp(v)).transpose();
  };
  for (Eigen::Index f = 0; f < in.rows(); ++f) {
    if (!usable[static_cast<std::size_t>(f)]) {
      q.middleRows(f * kJoints, kJoints).setConstant(std::numeric_limits<double>::quiet_NaN());
      continue;
    }
    for (std::size_t i = 0; i < model.inputs.size(); ++i)
      put(f, model.inputs[i], in.row(f).segment<3>(3 * static_cast<Eigen::Index>(i)).transpose());
    for (std::size_t o = 0; o < model.outputs.size(); ++o)
      put(f, model.outputs[o], out.row(f).segment<3>(3 * static_cast<Eigen::Index>(o)).transpose());
  }
}

}  // namespace

analysis::Quats predict_joints(const ReducedSensorModel& model, const analysis::Quats& raw,
                               double rate_hz, const analysis::Boresight& boresight,
                               const analysis::Quat& device_to_source) {
  std::vector<bool> usable;
  analysis::Quats q = measured_joints(model, raw, boresight, device_to_source, usable);
  analysis::RowMatrix in = input_maps(model, q);
  if (model.filter_hz) {
    const analysis::Iir f = analysis::butterworth_lowpass(2, *model.filter_hz, rate_hz);
    if (in.rows() <= f.padlen())
      throw std::invalid_argument("a trial of " + std::to_string(in.rows()) +
                                  " frames is too short for the model's filter");
    // Each run of usable frames on its own: a missing station must not bend its neighbours.
    for (Eigen::Index start = 0, end = 0; start < in.rows(); start = end) {
      for (end = start; end < in.rows() && usable[static_cast<std::size_t>(end)];) ++end;
      if (end - start > f.padlen())
        analysis::filtfilt(f, in.middleRows(start, end - start));
      else  // too short to filter: not predicted, as a frame without the stations
        for (Eigen::Index k = start; k < end; ++k) usable[static_cast<std::size_t>(k)] = false;
      end = std::max(end, start + 1);  // past an unusable frame
    }
  }
  complete(model, in, usable, q);
  return q;
}

LivePredictor::LivePredictor(std::shared_ptr<const ReducedSensorModel> model, double rate_hz)
    : model_(std::move(model)) {
  if (!model_->filter_hz) return;
  filter_.emplace(analysis::butterworth_lowpass(2, *model_->filter_hz, rate_hz),
                  3 * static_cast<Eigen::Index>(model_->inputs.size()), 2);
  delay_s_ = filter_->delay_samples() / rate_hz;
}

void LivePredictor::reset() {
  if (filter_) filter_->reset();
  last_s_.reset();
}

std::optional<analysis::Quats> LivePredictor::frame(const analysis::Quats& raw, double t_s,
                                                    const analysis::Boresight& boresight,
                                                    const analysis::Quat& device_to_source,
                                                    bool predict) {
  if (last_s_ && (t_s < *last_s_ || t_s > *last_s_ + kGapS)) reset();
  last_s_ = t_s;
  std::vector<bool> usable;
  analysis::Quats q = measured_joints(*model_, raw, boresight, device_to_source, usable);
  analysis::RowMatrix in = input_maps(*model_, q);
  if (!usable[0] || !in.allFinite()) {
    reset();
    return std::nullopt;
  }
  if (filter_) filter_->step(in.row(0));
  if (!predict) return std::nullopt;
  complete(*model_, in, usable, q);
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
  const double rate_hz =
      t->nominal_rate_hz ? *t->nominal_rate_hz : session_rate_hz(db, t->session_id);
  analysis::Quats q;
  try {
    q = predict_joints(
        *model,
        Eigen::Map<const analysis::Quats>(chunk.quaternions.data(),
                                          static_cast<Eigen::Index>(chunk.frames()) * 16, 4),
        rate_hz, *boresight, analysis::Quat(c[0], c[1], c[2], c[3]).normalized());
  } catch (const std::invalid_argument&) {  // too short for the filter, or a rate it cannot have
    return false;
  }
  storage::put_trial_prediction(db, trial, model->job_id,
                                std::vector<double>(q.data(), q.data() + q.size()));
  return true;
}

}  // namespace handlab::api
