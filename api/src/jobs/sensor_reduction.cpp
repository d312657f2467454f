// The `sensor-reduction` job (SPEC §6, result names §10): a network that predicts the other
// joints' exponential maps from a few joints', the joints chosen from the forest's ranking
// (the top joints, then each candidate of the next tier added in turn, the lowest test RMSE
// kept, then every joint whose two stations the layout already has), or given. Test RMSE per
// combination (paper Fig. 16) and per movement × joint (Fig. 17).
#include <handlab/analysis/forest.h>
#include <handlab/analysis/hand_model.h>
#include <handlab/analysis/network.h>
#include <handlab/analysis/rotation.h>
#include <handlab/api/errors.h>
#include <handlab/api/jobs.h>
#include <handlab/api/network_json.h>

#include <cmath>
#include <numbers>
#include <numeric>
#include <set>

#include "common.h"

namespace handlab::api {

JobOutput run_joint_ranking_job(const nlohmann::json& params, const JobInput& input,
                                const JobControl& control);  // jobs/joint_ranking.cpp

namespace {

using analysis::kJoints;
using analysis::kJointTable;
using nlohmann::json;

std::string joint_name(int j) { return std::string(kJointTable[static_cast<std::size_t>(j)].name); }

std::set<int> stations_of(const std::vector<int>& joints) {
  std::set<int> s;
  for (const int j : joints) {
    s.insert(kJointTable[static_cast<std::size_t>(j)].parent);
    s.insert(kJointTable[static_cast<std::size_t>(j)].child);
  }
  return s;
}

// One network from `inputs` to the other joints, trained on the split's training rows.
struct Fit {
  std::vector<int> inputs, outputs;
  analysis::Network net;
  analysis::TrainingCurve curve;
  double train_rmse = 0, test_rmse = 0;
  Eigen::MatrixXd y_test, y_hat;     // test rows × 3·outputs
  Eigen::MatrixXd train_errors_deg;  // training rows × outputs (eq. 6)
};

// Eq. 6 between expmaps y and ŷ (rows × 3·joints): the rotation angle of exp(y)⁻¹ ⊗ exp(ŷ).
Eigen::MatrixXd angle_errors_deg(const Eigen::MatrixXd& y, const Eigen::MatrixXd& y_hat) {
  Eigen::MatrixXd e(y.rows(), y.cols() / 3);
  for (Eigen::Index i = 0; i < y.rows(); ++i)
    for (Eigen::Index j = 0; j < e.cols(); ++j)
      e(i, j) = analysis::angle_between(analysis::exp(y.row(i).segment<3>(3 * j).transpose()),
                                        analysis::exp(y_hat.row(i).segment<3>(3 * j).transpose())) *
                180.0 / std::numbers::pi;
  return e;
}

double rms(const Eigen::MatrixXd& e) { return std::sqrt(e.array().square().mean()); }

// The VAF (eq. 8, total) on the training and on the test rows after every epoch (Fig. 15).
struct VafCurves {
  std::vector<double> train, test;
};

// Trained on the rows `test` does not hold out, tested on the others; with curves, the VAF
// after every epoch (the sweeps').
Fit fit_network(const LearningSet& set, const std::vector<bool>& test_rows,
                const std::vector<int>& inputs, const json& params, const JobControl& control,
                VafCurves* curves = nullptr) {
  Fit f;
  f.inputs = inputs;
  for (int j = 0; j < kJoints; ++j)
    if (std::find(inputs.begin(), inputs.end(), j) == inputs.end()) f.outputs.push_back(j);
  if (f.outputs.empty())
    throw InputError("params", 0, "/input_joints",
                     "the inputs are every joint: nothing is left to predict");
  const auto columns = [](const std::vector<int>& joints) {
    std::vector<Eigen::Index> c;
    for (const int j : joints)
      for (int k = 0; k < 3; ++k) c.push_back(3 * j + k);
    return c;
  };
  std::vector<Eigen::Index> train, test;
  for (std::size_t i = 0; i < test_rows.size(); ++i)
    (test_rows[i] ? test : train).push_back(static_cast<Eigen::Index>(i));
  const auto in = columns(f.inputs), out = columns(f.outputs);
  const analysis::Network::Matrix x_train = set.x(train, in).cast<float>(),
                                  y_train = set.x(train, out).cast<float>(),
                                  x_test = set.x(test, in).cast<float>();
  f.net = analysis::Network(
      static_cast<int>(in.size()),
      {{params.at("hidden").get<int>(), analysis::activation_from(params.at("activation"))},
       {static_cast<int>(out.size()), analysis::Activation::linear}},
      params.at("seed"));
  analysis::TrainOptions o;
  o.learning_rate = params.at("learning_rate");
  o.batch = params.at("batch");
  o.epochs = params.at("epochs");
  o.l2 = params.at("l2");
  o.seed = params.at("seed");
  o.threads = control.threads;
  f.y_test = set.x(test, out);
  const Eigen::MatrixXd y_train_d = curves ? y_train.cast<double>() : Eigen::MatrixXd();
  // Buffers kept from epoch to epoch: allocating the predictions of every training row anew
  // each time (tens of MiB) cost more in page faults than the epoch's training.
  struct Predicted {
    analysis::Network::Matrix y;
    Eigen::MatrixXd y_d;
  } train_hat, test_hat;
  f.curve = f.net.fit(x_train, y_train, o, [&](int, double) {
    control.check();
    if (!curves) return;
    const auto vaf = [&f](const Eigen::MatrixXd& y, const analysis::Network::Matrix& x,
                          Predicted& hat) {
      f.net.predict(x, hat.y);
      hat.y_d = hat.y.cast<double>();
      return analysis::variance_accounted_for(y, hat.y_d).total;
    };
    curves->train.push_back(vaf(y_train_d, x_train, train_hat));
    curves->test.push_back(vaf(f.y_test, x_test, test_hat));
  });
  f.train_errors_deg =
      angle_errors_deg(y_train.cast<double>(), f.net.predict(x_train).cast<double>());
  f.train_rmse = rms(f.train_errors_deg);
  f.y_hat = f.net.predict(x_test).cast<double>();
  f.test_rmse = rms(angle_errors_deg(f.y_test, f.y_hat));
  return f;
}

std::vector<int> joints_of(const json& names, const std::string& pointer) {
  std::vector<int> out;
  for (std::size_t i = 0; i < names.size(); ++i) {
    const auto j = analysis::joint_index(names[i].get<std::string>());
    if (!j)
      throw InputError("params", 0, pointer + "/" + std::to_string(i),
                       "no joint '" + names[i].get<std::string>() + "'");
    out.push_back(*j);
  }
  return out;
}

json names(const std::vector<int>& joints) {
  json out = json::array();
  for (const int j : joints) out.push_back(joint_name(j));
  return out;
}

// RMSE per movement × predicted joint of the rows' errors (rows × outputs, deg; movement[i] is
// row i's), with each movement's mean over joints: a heat map, and its cells into `cells_out`.
figures::Figure movement_joint_heat(const LearningSet& set, const std::vector<int>& outputs,
                                    const Eigen::MatrixXd& errors, const std::vector<int>& movement,
                                    json& cells_out) {
  figures::Figure heat;
  heat.kind = figures::FigureKind::heatmap;
  heat.x = {"predicted joint", std::nullopt, std::nullopt, false, false};
  heat.y = {"movement", std::nullopt, std::nullopt, false, false};
  for (const int j : outputs) heat.categories.push_back(joint_name(j));
  heat.categories.push_back("mean");
  cells_out = json::object();
  for (std::size_t m = 0; m < set.movements.size(); ++m) {
    std::vector<double> sq(outputs.size(), 0.0);
    std::size_t count = 0;
    for (Eigen::Index i = 0; i < errors.rows(); ++i) {
      if (movement[static_cast<std::size_t>(i)] != static_cast<int>(m)) continue;
      ++count;
      for (std::size_t k = 0; k < sq.size(); ++k)
        sq[k] += errors(i, static_cast<Eigen::Index>(k)) * errors(i, static_cast<Eigen::Index>(k));
    }
    if (count == 0) continue;
    json row = json::object();
    std::vector<double> cells;
    double all = 0;
    for (std::size_t k = 0; k < sq.size(); ++k) {
      cells.push_back(std::sqrt(sq[k] / static_cast<double>(count)));
      row[joint_name(outputs[k])] = cells.back();
      all += sq[k];
    }
    cells.push_back(std::sqrt(all / static_cast<double>(count * sq.size())));
    cells_out[set.movements[m]] = std::move(row);
    heat.rows.push_back(set.movements[m]);
    heat.cells.push_back(std::move(cells));
  }
  heat.height = std::max(440.0, 120.0 + 16.0 * static_cast<double>(heat.rows.size()));
  return heat;
}

}  // namespace

JobOutput run_sensor_reduction_job(const json& given, const JobInput& input,
                                   const JobControl& control) {
  json params = job_params("sensor-reduction", given);
  const auto joints = job_joints(input, detail::filter_param(params), control, 0.1);
  const LearningSet set = learning_set(input, joints, params.at("split"),
                                       params.at("test_fraction"), params.at("seed"));

  json combinations = json::array();
  Fit best;
  if (params.contains("input_joints")) {
    best = fit_network(set, set.test, joints_of(params.at("input_joints"), "/input_joints"), params,
                       control);
  } else {
    // The ranking: given, or from the forest (as the joint-ranking job).
    std::vector<int> ranking;
    if (params.contains("ranking")) {
      ranking = joints_of(params.at("ranking"), "/ranking");
    } else {  // the stored ranking of the same request (a pipeline's step), or a new one
      const json forest =
          params.value("ranking_params", json{{"filter_hz", params.at("filter_hz")},
                                              {"split", params.at("split")},
                                              {"test_fraction", params.at("test_fraction")},
                                              {"seed", params.at("seed")}});
      try {
        validate_job_params("joint-ranking", forest);
      } catch (const InputError& e) {
        throw e.within("params", "/ranking_params");
      }
      std::optional<PriorOutput> stored;
      if (input.prior) stored = input.prior("joint-ranking", forest);
      JobControl quiet;
      quiet.cancelled = control.cancelled;
      quiet.threads = control.threads;
      ranking = joints_of(stored ? stored->result.at("ranking")
                                 : run_joint_ranking_job(forest, input, quiet).result.at("ranking"),
                          "/ranking");
    }
    const auto top = static_cast<std::size_t>(params.at("top_joints").get<int>());
    const auto tier = static_cast<std::size_t>(params.at("candidates").get<int>());
    if (ranking.size() < top + 1)
      throw InputError("params", 0, "/ranking", "the ranking needs more joints than top_joints");
    const std::vector<int> base(ranking.begin(),
                                ranking.begin() + static_cast<std::ptrdiff_t>(top));
    const std::size_t n = std::min(tier, ranking.size() - top);
    for (std::size_t c = 0; c < n; ++c) {
      std::vector<int> inputs = base;
      inputs.push_back(ranking[top + c]);
      control.progress(0.15 + 0.75 * static_cast<double>(c) / static_cast<double>(n),
                       "network with " + joint_name(ranking[top + c]));
      Fit f = fit_network(set, set.test, inputs, params, control);
      combinations.push_back({{"input_joints", names(f.inputs)}, {"test_rmse_deg", f.test_rmse}});
      if (c == 0 || f.test_rmse < best.test_rmse) best = std::move(f);
    }
    // A joint whose two stations the layout has already costs no sensor: it joins the inputs.
    const std::set<int> layout = stations_of(best.inputs);
    std::vector<int> extended = best.inputs;
    for (int j = 0; j < kJoints; ++j)
      if (std::find(extended.begin(), extended.end(), j) == extended.end() &&
          layout.count(kJointTable[static_cast<std::size_t>(j)].parent) &&
          layout.count(kJointTable[static_cast<std::size_t>(j)].child))
        extended.push_back(j);
    if (extended.size() > best.inputs.size()) {
      best = fit_network(set, set.test, extended, params, control);
      combinations.push_back({{"input_joints", names(best.inputs)},
                              {"test_rmse_deg", best.test_rmse},
                              {"shared", true}});
    }
  }
  if (combinations.empty())
    combinations.push_back(
        {{"input_joints", names(best.inputs)}, {"test_rmse_deg", best.test_rmse}});

  // Fig. 15: training and test VAF after each epoch, per activation (at the sweep's first
  // learning rate) and per learning rate (with the job's activation), for the chosen inputs.
  json sweeps = nullptr;
  if (params.contains("sweep")) {
    const json& sw = params.at("sweep");
    const auto activations =
        sw.value("activations",
                 std::vector<std::string>{"sigmoid", "tanh", "relu", "linear", "exponential"});
    const auto rates = sw.value("learning_rates", std::vector<double>{0.001, 0.01, 0.025, 0.05});
    json base = params;
    base["epochs"] = sw.value("epochs", 100);
    sweeps = {{"epochs", base["epochs"]},
              {"activations", json::array()},
              {"learning_rates", json::array()}};
    const auto curve = [&](const std::string& group, const std::string& label, json p) {
      control.progress(0.9, "sweep: " + label);
      VafCurves vaf;
      fit_network(set, set.test, best.inputs, p, control, &vaf);
      sweeps[group].push_back({{"activation", p["activation"]},
                               {"learning_rate", p["learning_rate"]},
                               {"train_vaf_percent", vaf.train},
                               {"test_vaf_percent", vaf.test}});
    };
    for (const auto& a : activations) {
      json p = base;
      p["activation"] = a;
      p["learning_rate"] = rates.front();
      curve("activations", a, p);
    }
    for (const double lr : rates) {
      json p = base;
      p["learning_rate"] = lr;
      curve("learning_rates", "learning rate " + std::to_string(lr), p);
    }
  }

  // K-fold cross-validation of the chosen inputs: a network per fold, tested on it.
  json cv = nullptr;
  if (!params.at("cv").is_null()) {
    const int folds = params.at("cv");
    const std::vector<int> fold =
        cv_folds(set, params.at("split"), folds, params.at("seed"), input.source);
    std::vector<double> rmse, vaf;
    for (int k = 0; k < folds; ++k) {
      control.progress(0.9, "fold " + std::to_string(k + 1) + " of " + std::to_string(folds));
      std::vector<bool> held(fold.size());
      for (std::size_t i = 0; i < fold.size(); ++i) held[i] = fold[i] == k;
      const Fit f = fit_network(set, held, best.inputs, params, control);
      rmse.push_back(f.test_rmse);
      vaf.push_back(analysis::variance_accounted_for(f.y_test, f.y_hat).total);
    }
    cv = cv_summary(folds, "rmse_deg", rmse);
    cv.update(cv_summary(folds, "vaf_percent", vaf));
  }

  // Per movement × predicted joint, over the test rows and over the training rows (Fig. 17).
  std::vector<int> test_movement, train_movement;
  for (std::size_t i = 0; i < set.test.size(); ++i)
    (set.test[i] ? test_movement : train_movement).push_back(set.movement[i]);
  const Eigen::MatrixXd errors = angle_errors_deg(best.y_test, best.y_hat);
  json by_joint = json::object();
  for (std::size_t k = 0; k < best.outputs.size(); ++k)
    by_joint[joint_name(best.outputs[k])] =
        std::sqrt(errors.col(static_cast<Eigen::Index>(k)).array().square().mean());
  json by_movement, by_movement_train;
  figures::Figure heat = movement_joint_heat(set, best.outputs, errors, test_movement, by_movement);
  heat.name = "rmse_by_movement_joint";
  heat.title = "Test RMSE per movement and predicted joint (deg), with row means";
  figures::Figure train_heat = movement_joint_heat(set, best.outputs, best.train_errors_deg,
                                                   train_movement, by_movement_train);
  train_heat.name = "rmse_by_movement_joint_train";
  train_heat.title = "Training RMSE per movement and predicted joint (deg), with row means";

  figures::Figure bars;
  bars.name = "rmse_by_combination";
  bars.kind = figures::FigureKind::bar;
  bars.title = "Test RMSE of each combination of input joints";
  bars.x = {"input joints", std::nullopt, std::nullopt, false, false};
  bars.y = {"test RMSE (deg)", 0.0, std::nullopt, false, false};
  figures::Series s{"test RMSE", {}, {}, figures::Mark::points};
  for (const auto& c : combinations) {
    std::string label;
    for (const auto& j : c.at("input_joints"))
      label += (label.empty() ? "" : "+") + j.get<std::string>();
    bars.categories.push_back(label);
    s.y.push_back(c.at("test_rmse_deg"));
  }
  bars.series.push_back(std::move(s));
  bars.height = 520;

  JobOutput out;
  const analysis::Vaf vaf = analysis::variance_accounted_for(best.y_test, best.y_hat);
  if (!sweeps.is_null())
    for (const auto& [group, key, title] :
         {std::tuple{"activations", "activation", "activation functions"},
          std::tuple{"learning_rates", "learning_rate", "learning rates"}})
      for (const auto& [curve, suffix, rows] :
           {std::tuple{"test_vaf_percent", "", "Test"},
            std::tuple{"train_vaf_percent", "_train", "Training"}}) {
        figures::Figure fig;
        fig.name = std::string("vaf_by_") + key + suffix;
        fig.title = std::string(rows) + " VAF of the network for different " + title;
        fig.x = {"epoch", std::nullopt, std::nullopt, false, true};
        fig.y = {std::string(rows) + " VAF (%)", std::nullopt, 100.0, false, false};
        for (const auto& c : sweeps.at(group)) {
          figures::Series line{
              c.at(key).is_string() ? c.at(key).get<std::string>() : c.at(key).dump(),
              {},
              c.at(curve).get<std::vector<double>>(),
              figures::Mark::line};
          for (std::size_t e = 0; e < line.y.size(); ++e)
            line.x.push_back(static_cast<double>(e + 1));
          fig.series.push_back(std::move(line));
        }
        out.figures.push_back(std::move(fig));
      }
  const std::set<int> stations = stations_of(best.inputs);
  out.figures.insert(out.figures.begin(),
                     {std::move(bars), std::move(heat), std::move(train_heat)});
  out.result = {{"job", "sensor-reduction"},
                {"params", params},
                {"input_joints", names(best.inputs)},
                {"predicted_joints", names(best.outputs)},
                {"stations", std::vector<int>(stations.begin(), stations.end())},
                {"test_rmse_deg", best.test_rmse},
                {"train_rmse_deg", best.train_rmse},
                {"vaf_percent", vaf.total},
                {"vaf_per_column_percent", vaf.per_column},
                {"combinations", std::move(combinations)},
                {"rmse_by_movement_joint", std::move(by_movement)},
                {"rmse_by_movement_joint_train", std::move(by_movement_train)},
                {"rmse_by_joint", by_joint},
                {"split", set.split},
                {"epochs", best.curve.loss.size()},
                {"model", network_to_json(best.net)}};
  if (!sweeps.is_null()) out.result["sweeps"] = std::move(sweeps);
  if (!cv.is_null()) out.result["cv"] = std::move(cv);
  control.progress(1.0, "done");
  return out;
}

}  // namespace handlab::api
