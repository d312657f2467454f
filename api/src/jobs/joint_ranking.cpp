// The `joint-ranking` job (SPEC §6, result names §10): a random forest on every participant's
// exponential maps labelled by movement; accuracy on the held-out split, mean-decrease-in-impurity
// importance per feature and per joint, the joints ranked (paper Fig. 14).
#include <handlab/analysis/forest.h>
#include <handlab/analysis/hand_model.h>
#include <handlab/api/jobs.h>

#include <numeric>

#include "common.h"

namespace handlab::api {

using nlohmann::json;

namespace {

// The frames of a learning set that `take` picks, as features and movement labels.
struct Rows {
  analysis::FeatureMatrix x;
  std::vector<int> y;
};
template <class Take>
Rows rows_where(const LearningSet& set, Take take) {
  std::size_t n = 0;
  for (std::size_t i = 0; i < set.trial.size(); ++i) n += take(i);
  Rows r{analysis::FeatureMatrix(static_cast<Eigen::Index>(n), set.x.cols()), {}};
  r.y.reserve(n);
  for (std::size_t i = 0; i < set.trial.size(); ++i)
    if (take(i)) {
      r.x.row(static_cast<Eigen::Index>(r.y.size())) =
          set.x.row(static_cast<Eigen::Index>(i)).cast<float>();
      r.y.push_back(set.movement[i]);
    }
  return r;
}

}  // namespace

JobOutput run_joint_ranking_job(const json& given, const JobInput& input,
                                const JobControl& control) {
  using analysis::kJoints;
  json params = job_params("joint-ranking", given);
  const auto seed = params.at("seed").get<std::uint64_t>();
  const std::vector<analysis::Quats> joints =
      job_joints(input, detail::filter_param(params), control, 0.2);
  const LearningSet set =
      learning_set(input, joints, params.at("split"), params.at("test_fraction"), seed);
  const int folds = params.at("cv").is_null() ? 0 : params.at("cv").get<int>();
  const std::vector<int> fold =
      folds ? cv_folds(set, params.at("split"), folds, seed, input.source) : std::vector<int>{};

  analysis::ForestOptions o;
  o.trees = params.at("trees");
  o.max_features = params.at("max_features");
  o.splits = params.at("splits") == "exact" ? analysis::Splits::exact : analysis::Splits::binned;
  o.seed = seed;
  o.threads = control.threads;
  // The held-out split's forest, then one per fold; each its share of the progress.
  const double share = 0.75 / (folds + 1);
  int fits = 0;
  const auto fit = [&](const Rows& train, const std::string& what) {
    const double from = 0.2 + share * fits++;
    return analysis::RandomForest::fit(
        train.x, train.y, static_cast<int>(set.movements.size()), o, [&](int built) {
          control.check();
          control.progress(from + share * built / o.trees, what + "tree " + std::to_string(built) +
                                                               " of " + std::to_string(o.trees));
        });
  };
  const analysis::RandomForest forest =
      fit(rows_where(set, [&](auto i) { return !set.test[i]; }), "");
  const Rows test = rows_where(set, [&](auto i) { return set.test[i]; });
  const double accuracy = analysis::accuracy(test.y, forest.predict(test.x));
  std::vector<double> fold_accuracy;
  for (int f = 0; f < folds; ++f) {
    const std::string what =
        "fold " + std::to_string(f + 1) + " of " + std::to_string(folds) + ": ";
    const auto model = fit(rows_where(set, [&](auto i) { return fold[i] != f; }), what);
    const Rows held = rows_where(set, [&](auto i) { return fold[i] == f; });
    fold_accuracy.push_back(analysis::accuracy(held.y, model.predict(held.x)));
  }

  const Eigen::VectorXd& fi = forest.feature_importances();
  std::vector<double> joint(kJoints, 0.0);
  for (int j = 0; j < kJoints; ++j) joint[static_cast<std::size_t>(j)] = fi.segment(3 * j, 3).sum();
  std::vector<int> order(kJoints);
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) {
    return joint[static_cast<std::size_t>(a)] > joint[static_cast<std::size_t>(b)];
  });
  json joint_importance = json::object(), ranking = json::array();
  for (int j = 0; j < kJoints; ++j)
    joint_importance[std::string(analysis::kJointTable[static_cast<std::size_t>(j)].name)] =
        joint[static_cast<std::size_t>(j)];
  figures::Figure bars;
  bars.name = "joint_importance";
  bars.kind = figures::FigureKind::bar;
  bars.title = "Joint importance (random forest, mean decrease in Gini impurity)";
  bars.x = {"joint", std::nullopt, std::nullopt, false, false};
  bars.y = {"normalised importance", 0.0, std::nullopt, false, false};
  figures::Series s{"importance", {}, {}, figures::Mark::points};
  for (const int j : order) {
    const std::string name(analysis::kJointTable[static_cast<std::size_t>(j)].name);
    ranking.push_back(name);
    bars.categories.push_back(name);
    s.y.push_back(joint[static_cast<std::size_t>(j)]);
  }
  bars.series.push_back(std::move(s));

  std::size_t nodes = 0;
  for (const auto& t : forest.trees()) nodes += t.nodes.size();
  JobOutput out;
  out.figures.push_back(std::move(bars));
  out.result = {
      {"job", "joint-ranking"},
      {"params", params},
      {"accuracy", accuracy},
      {"feature_importance", std::vector<double>(fi.data(), fi.data() + fi.size())},
      {"joint_importance", std::move(joint_importance)},
      {"ranking", std::move(ranking)},
      {"split", set.split},
      {"classes", set.movements},
      {"forest",
       {{"trees", o.trees}, {"nodes", nodes}, {"seed", seed}, {"splits", params.at("splits")}}}};
  if (folds) out.result["cv"] = cv_summary(folds, "accuracy", fold_accuracy);
  control.progress(1.0, "done");
  return out;
}

}  // namespace handlab::api
