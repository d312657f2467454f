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

JobOutput run_joint_ranking_job(const json& given, const JobInput& input,
                                const JobControl& control) {
  using analysis::kJoints;
  json params{{"filter_hz", 5.0}, {"trees", 100},     {"max_features", 0},
              {"seed", 0},        {"split", "trial"}, {"test_fraction", 0.2}};
  params.update(given);
  const auto seed = params.at("seed").get<std::uint64_t>();
  const std::vector<analysis::Quats> joints =
      job_joints(input, detail::filter_param(params), control, 0.2);
  const LearningSet set =
      learning_set(input, joints, params.at("split"), params.at("test_fraction"), seed);

  const std::size_t n_test = set.test_rows(), n_train = set.test.size() - n_test;
  analysis::FeatureMatrix train(static_cast<Eigen::Index>(n_train), set.x.cols()),
      test(static_cast<Eigen::Index>(n_test), set.x.cols());
  std::vector<int> y_train, y_test;
  for (std::size_t i = 0; i < set.test.size(); ++i) {
    const auto row = set.x.row(static_cast<Eigen::Index>(i)).cast<float>();
    if (set.test[i]) {
      test.row(static_cast<Eigen::Index>(y_test.size())) = row;
      y_test.push_back(set.movement[i]);
    } else {
      train.row(static_cast<Eigen::Index>(y_train.size())) = row;
      y_train.push_back(set.movement[i]);
    }
  }
  analysis::ForestOptions o;
  o.trees = params.at("trees");
  o.max_features = params.at("max_features");
  o.seed = seed;
  o.threads = control.threads;
  const analysis::RandomForest forest = analysis::RandomForest::fit(
      train, y_train, static_cast<int>(set.movements.size()), o, [&](int built) {
        control.check();
        control.progress(0.2 + 0.75 * built / o.trees,
                         "tree " + std::to_string(built) + " of " + std::to_string(o.trees));
      });
  const double accuracy = analysis::accuracy(y_test, forest.predict(test));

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
  bars.kind = "bar";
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
  out.result = {{"job", "joint-ranking"},
                {"params", params},
                {"accuracy", accuracy},
                {"feature_importance", std::vector<double>(fi.data(), fi.data() + fi.size())},
                {"joint_importance", std::move(joint_importance)},
                {"ranking", std::move(ranking)},
                {"split", set.split},
                {"classes", set.movements},
                {"forest", {{"trees", o.trees}, {"nodes", nodes}, {"seed", seed}}}};
  control.progress(1.0, "done");
  return out;
}

}  // namespace handlab::api
