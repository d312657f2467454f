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

// A vector file's X (rows of feature values) as the forest's features.
FeatureMatrix features(const json& rows) {
  FeatureMatrix x(static_cast<Eigen::Index>(rows.size()),
                  static_cast<Eigen::Index>(rows.at(0).size()));
  for (std::size_t i = 0; i < rows.size(); ++i)
    for (std::size_t f = 0; f < rows[i].size(); ++f)
      x(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(f)) = rows[i][f].get<float>();
  return x;
}

// One tree on every row with every feature tried: scikit-learn's DecisionTreeClassifier.
TEST(Forest, OneTreeWithoutBootstrapIsScikitLearnsDecisionTree) {
  const json v = test::load_json("vectors/gini.json");
  const double tol = v.at("tolerance");
  for (const auto& c : v.at("cases").at("tree")) {
    const FeatureMatrix x = features(c.at("X"));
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

// Our tree against scikit-learn's from `sk_node` down: the same split (or one tied with it that
// parts the rows alike, maybe with the sides swapped), impurity, weight and class fractions.
void expect_same_tree(const DecisionTree& ours, int node, const json& sk, int sk_node,
                      const std::string& where, int& compared) {
  const auto& n = ours.nodes[static_cast<std::size_t>(node)];
  const auto at = static_cast<std::size_t>(sk_node);
  ++compared;
  EXPECT_NEAR(n.impurity, sk.at("impurity")[at].get<double>(), 1e-12) << where;
  EXPECT_EQ(n.weight, sk.at("weighted_n_node_samples")[at].get<double>()) << where;
  const int sk_left = sk.at("children_left")[at], sk_right = sk.at("children_right")[at];
  if (sk_left < 0 || n.feature < 0) {
    ASSERT_EQ(n.feature < 0, sk_left < 0) << where << ": a leaf on one side only";
    const auto counts = sk.at("value")[at].get<std::vector<double>>();
    for (int m = n.left; m < n.right; ++m) {
      const auto& [k, fraction] = ours.leaf_mass[static_cast<std::size_t>(m)];
      EXPECT_NEAR(fraction, counts[static_cast<std::size_t>(k)] / n.weight, 1e-6) << where;
    }
    return;
  }
  bool same_sides = n.feature == sk.at("feature")[at] && n.threshold == sk.at("threshold")[at];
  bool tied = false;
  if (!same_sides && sk.at("tied_splits").contains(std::to_string(sk_node)))
    for (const auto& alt : sk.at("tied_splits").at(std::to_string(sk_node)))
      if (n.feature == alt[0] && n.threshold == alt[1].get<double>()) {
        tied = true;
        same_sides = alt[2];
      }
  ASSERT_TRUE(same_sides || tied) << where << ": ours splits feature " << n.feature << " at "
                                  << n.threshold << ", scikit-learn's " << sk.at("feature")[at]
                                  << " at " << sk.at("threshold")[at];
  expect_same_tree(ours, n.left, sk, same_sides ? sk_left : sk_right, where + "L", compared);
  expect_same_tree(ours, n.right, sk, same_sides ? sk_right : sk_left, where + "R", compared);
}

// Issue 17 item 4: exact splits on features of hundreds of distinct values are scikit-learn's,
// node for node (tests/data/forest/make_exact_trees.py); 256 bins are not.
TEST(Forest, ExactSplitsGrowScikitLearnsTreeNodeForNode) {
  const json v = test::load_json("forest/exact_trees.json");
  int binned_differs = 0;
  for (const auto& c : v.at("cases")) {
    SCOPED_TRACE(c.at("name").get<std::string>());
    const FeatureMatrix x = features(c.at("X"));
    const auto y = c.at("y").get<std::vector<int>>();
    const int classes = *std::max_element(y.begin(), y.end()) + 1;
    ForestOptions o;
    o.trees = 1;
    o.bootstrap = false;
    o.max_features = static_cast<int>(x.cols());
    o.splits = Splits::exact;
    const RandomForest forest = RandomForest::fit(x, y, classes, o);
    const DecisionTree& tree = forest.trees().at(0);
    EXPECT_EQ(tree.nodes.size(), c.at("n_nodes").get<std::size_t>());
    int compared = 0;
    expect_same_tree(tree, 0, c, 0, "root ", compared);
    EXPECT_EQ(compared, c.at("n_nodes").get<int>());
    if (c.at("tied_splits").empty()) {  // else a tie may credit another feature
      const auto expected = c.at("feature_importances").get<std::vector<double>>();
      for (std::size_t f = 0; f < expected.size(); ++f)
        EXPECT_NEAR(forest.feature_importances()[static_cast<Eigen::Index>(f)], expected[f], 1e-12)
            << "feature " << f;
    }
    EXPECT_EQ(forest.predict(x), y);

    o.splits = Splits::binned;
    const DecisionTree binned = RandomForest::fit(x, y, classes, o).trees().at(0);
    binned_differs += binned.nodes[0].threshold != tree.nodes[0].threshold;
  }
  EXPECT_GE(binned_differs, 3);  // the vectors tell the two apart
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
  EXPECT_EQ(calls, 3);  // not called again, whichever thread built the next tree
}

}  // namespace
}  // namespace handlab::analysis
