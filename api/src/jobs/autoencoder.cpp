// The `autoencoder` job (SPEC §5, result names §10): per participant, linear and deep
// autoencoders with a bottleneck of k = 1..6 on the hemispherised joint quaternions (60 values)
// or on the exponential maps about the joints' Markley means (45), trained on the split's
// training frames and scored by the angle RMSE (eq. 6) of the rotations they give back; PCA on
// the same split beside them (paper Fig. 13).
#include <handlab/analysis/network.h>
#include <handlab/analysis/pca.h>
#include <handlab/analysis/random.h>
#include <handlab/analysis/rotation.h>
#include <handlab/api/errors.h>
#include <handlab/api/jobs.h>
#include <handlab/api/network_json.h>

#include <cmath>
#include <map>

#include "common.h"

namespace handlab::api {
namespace {

using analysis::kJoints;
using nlohmann::json;

// The joint quaternions (15 rows each) of the given frames.
analysis::Quats frames_of(const analysis::Quats& q, const std::vector<Eigen::Index>& frames) {
  analysis::Quats out(static_cast<Eigen::Index>(frames.size()) * kJoints, 4);
  for (std::size_t i = 0; i < frames.size(); ++i)
    out.middleRows(static_cast<Eigen::Index>(i) * kJoints, kJoints) =
        q.middleRows(frames[i] * kJoints, kJoints);
  return out;
}

// The rotations an autoencoder's outputs stand for: quaternions renormalised, or μⱼ ⊗ exp(r).
analysis::Quats rotations(const std::string& representation, const analysis::RowMatrix& out,
                          const analysis::ExpmapFeatures& f) {
  if (representation == "expmap") return analysis::joints_from_features(f.mu, out);
  analysis::Quats q = Eigen::Map<const analysis::Quats>(out.data(), out.rows() * kJoints, 4);
  q.rowwise().normalize();
  return q;
}

std::vector<analysis::LayerSpec> architecture(const std::string& kind, int inputs, int k) {
  using analysis::Activation;
  if (kind == "linear") return {{k, Activation::linear}, {inputs, Activation::linear}};
  const int a = static_cast<int>(std::lround(2.0 * inputs / 3.0)),
            b = static_cast<int>(std::lround(inputs / 3.0));
  return {{a, Activation::tanh}, {b, Activation::tanh}, {k, Activation::linear},
          {b, Activation::tanh}, {a, Activation::tanh}, {inputs, Activation::linear}};
}

}  // namespace

JobOutput run_autoencoder_job(const json& given, const JobInput& input, const JobControl& control) {
  json params = job_params("autoencoder", given);
  const auto representations = params.at("representations").get<std::vector<std::string>>();
  const auto architectures = params.at("architectures").get<std::vector<std::string>>();
  const auto ks = params.at("k").get<std::vector<int>>();
  const auto joints = job_joints(input, detail::filter_param(params), control, 0.05);
  const LearningSet set = learning_set(input, joints, params.at("split"),
                                       params.at("test_fraction"), params.at("seed"));
  analysis::TrainOptions o;
  o.learning_rate = params.at("learning_rate");
  o.batch = params.at("batch");
  o.epochs = params.at("epochs");
  o.seed = params.at("seed");
  o.threads = control.threads;

  std::vector<std::string> participants;
  for (const auto& t : input.trials)
    if (std::find(participants.begin(), participants.end(), t.samples.id.participant) ==
        participants.end())
      participants.push_back(t.samples.id.participant);
  const double configurations = static_cast<double>(participants.size() * representations.size() *
                                                    architectures.size() * ks.size());
  int done = 0;
  json results = json::array(), pca_results = json::array(), models = json::object();
  // Frames of the set are in input order: each trial's frames from `first[t]` on.
  std::vector<Eigen::Index> first(input.trials.size() + 1, 0);
  for (std::size_t t = 0; t < input.trials.size(); ++t)
    first[t + 1] = first[t] + joints[t].rows() / kJoints;
  for (const std::string& who : participants) {
    control.check();
    std::vector<Eigen::Index> train, test;  // frame indices into this participant's frames
    Eigen::Index n = 0;
    for (std::size_t t = 0; t < input.trials.size(); ++t)
      if (input.trials[t].samples.id.participant == who) n += first[t + 1] - first[t];
    analysis::Quats q(n * kJoints, 4);
    Eigen::Index at = 0;
    for (std::size_t t = 0; t < input.trials.size(); ++t) {
      if (input.trials[t].samples.id.participant != who) continue;
      q.middleRows(at * kJoints, joints[t].rows()) = joints[t];
      for (Eigen::Index f = first[t]; f < first[t + 1]; ++f)
        (set.test[static_cast<std::size_t>(f)] ? test : train).push_back(at + f - first[t]);
      at += first[t + 1] - first[t];
    }
    if (train.empty() || test.empty()) continue;  // the split held out none or all of them
    analysis::ExpmapFeatures f;
    try {
      f = analysis::expmap_features(q);
    } catch (const std::invalid_argument& e) {
      throw InputError(input.source, 0, "", "participant " + who + ": " + e.what());
    }
    analysis::RowMatrix quat(n, 4 * kJoints);  // hemispherised against μⱼ, as the features
    for (Eigen::Index i = 0; i < n; ++i)
      for (int j = 0; j < kJoints; ++j) {
        analysis::Quat v = q.row(i * kJoints + j).transpose();
        if (v.dot(f.mu[static_cast<std::size_t>(j)]) < 0) v = -v;
        quat.row(i).segment<4>(4 * j) = v.transpose();
      }
    const analysis::Quats q_train = frames_of(q, train), q_test = frames_of(q, test);

    const analysis::RowMatrix x_train = f.x(train, Eigen::all), x_test = f.x(test, Eigen::all);
    const analysis::Pca pca = analysis::fit_pca(x_train);
    for (const int k : ks) {
      const auto rmse = [&](const analysis::RowMatrix& x, const analysis::Quats& truth) {
        return analysis::angle_rmse_deg(
            truth, analysis::joints_from_features(f.mu, analysis::reconstruct(pca, x, k)));
      };
      pca_results.push_back({{"participant", who},
                             {"representation", "expmap"},
                             {"k", k},
                             {"train_rmse_deg", rmse(x_train, q_train)},
                             {"test_rmse_deg", rmse(x_test, q_test)}});
    }

    for (const std::string& rep : representations) {
      const analysis::RowMatrix& all = rep == "expmap" ? f.x : quat;
      const analysis::Network::Matrix train_in = all(train, Eigen::all).cast<float>(),
                                      test_in = all(test, Eigen::all).cast<float>();
      const int inputs = static_cast<int>(all.cols());
      for (const std::string& arch : architectures)
        for (const int k : ks) {
          control.progress(
              0.05 + 0.95 * done / configurations,
              who + ": " + arch + " autoencoder on " + rep + ", k = " + std::to_string(k));
          analysis::Network net(inputs, architecture(arch, inputs, k),
                                analysis::stream_seed(o.seed, static_cast<std::uint64_t>(done)));
          const analysis::TrainingCurve curve =
              net.fit(train_in, train_in, o, [&](int, double) { control.check(); });
          const auto score = [&](const analysis::Network::Matrix& in,
                                 const analysis::Quats& truth) {
            return analysis::angle_rmse_deg(truth,
                                            rotations(rep, net.predict(in).cast<double>(), f));
          };
          results.push_back({{"participant", who},
                             {"representation", rep},
                             {"architecture", arch},
                             {"k", k},
                             {"train_rmse_deg", score(train_in, q_train)},
                             {"test_rmse_deg", score(test_in, q_test)},
                             {"epochs", curve.loss.size()},
                             {"loss", curve.loss}});
          if (params.at("keep_models").get<bool>())
            models[who + "/" + rep + "/" + arch + "/" + std::to_string(k)] = network_to_json(net);
          ++done;
        }
    }
  }
  if (results.empty())
    throw InputError(input.source, 0, "", "no participant has frames on both sides of the split");

  // Fig. 13: test RMSE against k, averaged over participants, per method.
  figures::Figure fig;
  fig.name = "rmse_vs_k";
  fig.title = "Test reconstruction error with k components (mean over participants)";
  fig.x = {"bottleneck / components kept (k)", std::nullopt, std::nullopt, false, true};
  fig.y = {"test RMSE (deg)", 0.0, std::nullopt, false, false};
  const auto series = [&](const std::string& label, const json& rows, const auto& keep) {
    std::map<int, std::pair<double, int>> by_k;
    for (const auto& r : rows)
      if (keep(r)) {
        auto& [sum, count] = by_k[r.at("k").get<int>()];
        sum += r.at("test_rmse_deg").get<double>();
        ++count;
      }
    figures::Series s{label, {}, {}, figures::Mark::line_points};
    for (const auto& [k, v] : by_k) {
      s.x.push_back(k);
      s.y.push_back(v.first / v.second);
    }
    if (!s.x.empty()) fig.series.push_back(std::move(s));
  };
  series("PCA (exp. maps)", pca_results, [](const json&) { return true; });
  for (const std::string& rep : representations)
    for (const std::string& arch : architectures)
      series(arch + " AE (" + (rep == "expmap" ? "exp. maps" : "quaternions") + ")", results,
             [&](const json& r) {
               return r.at("representation") == rep && r.at("architecture") == arch;
             });

  JobOutput out;
  out.figures.push_back(std::move(fig));
  out.result = {{"job", "autoencoder"},
                {"params", params},
                {"results", std::move(results)},
                {"pca", std::move(pca_results)},
                {"split", set.split}};
  if (params.at("keep_models").get<bool>()) out.result["models"] = std::move(models);
  control.progress(1.0, "done");
  return out;
}

}  // namespace handlab::api
