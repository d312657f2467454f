// The random forest against scikit-learn's reference vectors (gini.json: impurities, split
// decreases, small trees with known importances) and on toy sets whose answer is known.
#include <gtest/gtest.h>
#include <handlab/analysis/forest.h>
#include <handlab/analysis/random.h>

#include "test_data.h"

namespace handlab::analysis {
namespace {

using nlohmann::json;

std::vector<double> class_counts(const std::vector<int>& labels, const std::vector<int>& mask,
                                 int want) {
  std::vector<double> counts;
  for (std::size_t i = 0; i < labels.size(); ++i) {
    if (want >= 0 && mask[i] != want) continue;
    const auto k = static_cast<std::size_t>(labels[i]);
    if (counts.size() <= k) counts.resize(k + 1, 0.0);
    counts[k] += 1.0;
  }
  return counts;
}

TEST(Gini, ImpuritiesAndSplitDecreasesAreTheReferences) {
  const json v = test::load_json("vectors/gini.json");
  const double tol = v.at("tolerance");
  for (const auto& c : v.at("cases").at("impurity"))
    EXPECT_NEAR(gini_impurity(c.at("counts").get<std::vector<double>>()), c.at("gini"), tol);
  for (const auto& c : v.at("cases").at("split")) {
    const auto labels = c.at("labels").get<std::vector<int>>();
    const auto mask = c.at("left_mask").get<std::vector<int>>();
    const double parent = gini_impurity(class_counts(labels, mask, -1));
    const double left = gini_impurity(class_counts(labels, mask, 1));
    const double right = gini_impurity(class_counts(labels, mask, 0));
    const double n = static_cast<double>(labels.size());
    const double n_left = static_cast<double>(std::count(mask.begin(), mask.end(), 1));
    EXPECT_NEAR(parent, c.at("gini_parent"), tol);
    EXPECT_NEAR(left, c.at("gini_left"), tol);
    EXPECT_NEAR(right, c.at("gini_right"), tol);
    EXPECT_NEAR(parent - n_left / n * left - (n - n_left) / n * right, c.at("decrease"), tol);
  }
}

// One tree on every row with every feature tried: scikit-learn's DecisionTreeClassifier.
TEST(Forest, OneTreeWithoutBootstrapIsScikitLearnsDecisionTree) {
  const json v = test::load_json("vectors/gini.json");
  const double tol = v.at("tolerance");
  for (const auto& c : v.at("cases").at("tree")) {
    const auto rows = c.at("X").get<std::vector<std::vector<double>>>();
    FeatureMatrix x(static_cast<Eigen::Index>(rows.size()),
                    static_cast<Eigen::Index>(rows[0].size()));
    for (std::size_t i = 0; i < rows.size(); ++i)
      for (std::size_t f = 0; f < rows[i].size(); ++f)
        x(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(f)) =
            static_cast<float>(rows[i][f]);
    const auto y = c.at("y").get<std::vector<int>>();
    ForestOptions o;
    o.trees = 1;
    o.bootstrap = false;
    o.max_features = static_cast<int>(x.cols());
    const RandomForest forest =
        RandomForest::fit(x, y, *std::max_element(y.begin(), y.end()) + 1, o);
    const auto& tree = forest.trees().at(0);
    EXPECT_EQ(tree.nodes.size(), c.at("n_nodes").get<std::size_t>());
    EXPECT_EQ(tree.nodes[0].feature, c.at("root").at("feature"));
    EXPECT_NEAR(tree.nodes[0].threshold, c.at("root").at("threshold"), tol);
    EXPECT_NEAR(tree.nodes[0].impurity, c.at("root").at("gini"), tol);
    const auto expected = c.at("feature_importances").get<std::vector<double>>();
    for (std::size_t f = 0; f < expected.size(); ++f)
      EXPECT_NEAR(forest.feature_importances()[static_cast<Eigen::Index>(f)], expected[f], tol)
          << "feature " << f;
    EXPECT_EQ(forest.predict(x), y);  // grown until pure
  }
}

// Four classes in the quadrants of features 0 and 1, with three noise features.
struct Toy {
  FeatureMatrix x;
  std::vector<int> y;
};
Toy quadrants(int n, std::uint64_t seed) {
  Random rng(seed);
  Toy t{FeatureMatrix(n, 5), std::vector<int>(static_cast<std::size_t>(n))};
  for (int i = 0; i < n; ++i) {
    for (int f = 0; f < 5; ++f) t.x(i, f) = static_cast<float>(rng.uniform(-1.0, 1.0));
    t.y[static_cast<std::size_t>(i)] = (t.x(i, 0) > 0 ? 1 : 0) + (t.x(i, 1) > 0 ? 2 : 0);
  }
  return t;
}

TEST(Forest, LearnsASeparableSetAndRanksItsFeatures) {
  const Toy train = quadrants(4000, 1), test = quadrants(1000, 2);
  ForestOptions o;
  o.trees = 30;
  const RandomForest forest = RandomForest::fit(train.x, train.y, 4, o);
  EXPECT_DOUBLE_EQ(accuracy(train.y, forest.predict(train.x)), 1.0);
  EXPECT_GT(accuracy(test.y, forest.predict(test.x)), 0.98);
  const Eigen::VectorXd& imp = forest.feature_importances();
  EXPECT_NEAR(imp.sum(), 1.0, 1e-12);
  EXPECT_GT(std::min(imp[0], imp[1]), 4 * imp.tail(3).maxCoeff());
  const Eigen::MatrixXd proba = forest.predict_proba(test.x);
  EXPECT_LT((proba.rowwise().sum().array() - 1.0).abs().maxCoeff(), 1e-6);
}

TEST(Forest, ASeedReproducesTheForestBitForBitWhateverTheThreads) {
  const Toy t = quadrants(3000, 3);
  ForestOptions o;
  o.trees = 12;
  o.seed = 42;
  o.threads = 1;
  const RandomForest one = RandomForest::fit(t.x, t.y, 4, o);
  o.threads = 2;
  const RandomForest two = RandomForest::fit(t.x, t.y, 4, o);
  EXPECT_EQ(one.feature_importances(), two.feature_importances());
  EXPECT_EQ(one.predict_proba(t.x), two.predict_proba(t.x));
  o.seed = 43;
  EXPECT_NE(RandomForest::fit(t.x, t.y, 4, o).feature_importances(), one.feature_importances());
}

TEST(Forest, QuantileBinsOfManyDistinctValuesStillSplitCorrectly) {
  const Toy train = quadrants(20000, 4), test = quadrants(2000, 5);
  ForestOptions o;
  o.trees = 10;
  o.max_bins = 16;  // far fewer bins than values: splits fall between bins
  const RandomForest forest = RandomForest::fit(train.x, train.y, 4, o);
  EXPECT_GT(accuracy(test.y, forest.predict(test.x)), 0.98);
}

TEST(Forest, BadInputIsRefused) {
  const Toy t = quadrants(10, 6);
  std::vector<int> y = t.y;
  y[3] = 7;
  EXPECT_THROW(RandomForest::fit(t.x, y, 4, {}), std::invalid_argument);
  FeatureMatrix x = t.x;
  x(2, 1) = std::numeric_limits<float>::quiet_NaN();
  EXPECT_THROW(RandomForest::fit(x, t.y, 4, {}), std::invalid_argument);
  EXPECT_THROW(RandomForest::fit(t.x, std::vector<int>(3, 0), 4, {}), std::invalid_argument);
}

TEST(Forest, WhatTheProgressCallbackThrowsStopsTheFit) {
  const Toy t = quadrants(500, 7);
  ForestOptions o;
  o.trees = 50;
  int calls = 0;
  EXPECT_THROW(RandomForest::fit(t.x, t.y, 4, o,
                                 [&](int done) {
                                   calls = done;
                                   if (done == 3) throw std::runtime_error("cancelled");
                                 }),
               std::runtime_error);
  EXPECT_LT(calls, 50);
}

}  // namespace
}  // namespace handlab::analysis
