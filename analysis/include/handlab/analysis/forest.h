#pragma once
// Random-forest classifier (SPEC §6), as scikit-learn's RandomForestClassifier: bootstrap rows
// (as per-row counts), ⌊√p⌋ features tried per split, Gini impurity (eq. 7), trees grown until
// their leaves are pure, mean-decrease-in-impurity importances, class probabilities averaged
// over the trees.
//
// Inside, each feature is coded once into bins. With exact splits every distinct value is a bin
// (a 32-bit rank), so the splits are scikit-learn's: midpoints between consecutive values present
// in the node, values within 1e-7 of each other taken as one (its FEATURE_THRESHOLD). Binned
// splits (the faster default) code a feature into at most 256 bins: one per value when it has at
// most 256 distinct values (exact again), else cut at quantiles, splits falling between the bins
// present in the node. A node's candidate splits come from a class histogram per bin (large
// nodes) or a sort of the node's (bin, class) integer keys (small ones), instead of a sort of the
// feature values at every node.
#include <Eigen/Dense>
#include <cstdint>
#include <functional>
#include <span>
#include <vector>

namespace handlab::analysis {

using FeatureMatrix = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic>;  // samples × features

enum class Splits { binned, exact };

struct ForestOptions {
  int trees = 100;
  int max_features = 0;  // features tried per split; 0: ⌊√p⌋
  bool bootstrap = true;
  std::uint64_t seed = 0;
  int threads = 2;
  Splits splits = Splits::binned;
  int max_bins = 256;  // 2..256, binned splits
};

struct DecisionTree {
  struct Node {
    int feature = -1;         // -1: a leaf
    double threshold = 0.0;   // x ≤ threshold goes left
    int left = 0, right = 0;  // children; for a leaf, its class fractions [left, right)
    double weight = 0.0;      // weighted samples reaching the node (bootstrap counts)
    double impurity = 0.0;    // Gini
  };
  std::vector<Node> nodes;                       // nodes[0] is the root
  std::vector<std::pair<int, float>> leaf_mass;  // (class, fraction) of each leaf
};

class RandomForest {
 public:
  using Trees = std::vector<DecisionTree>;
  // x: samples × features; y: labels 0..n_classes−1. tree_done(n) runs after each tree (on a
  // worker, one call at a time) with the number built; what it throws stops the fit and is
  // rethrown here (a cancelled job). Throws std::invalid_argument for unusable input.
  static RandomForest fit(const FeatureMatrix& x, std::span<const int> y, int n_classes,
                          const ForestOptions& options,
                          const std::function<void(int)>& tree_done = {});

  Eigen::MatrixXd predict_proba(const FeatureMatrix& x) const;  // samples × classes
  std::vector<int> predict(const FeatureMatrix& x) const;       // most probable, lowest on ties
  // Mean decrease in impurity per feature, normalised to sum 1 (all zero when no tree split).
  const Eigen::VectorXd& feature_importances() const { return importances_; }
  const Trees& trees() const { return trees_; }
  int classes() const { return classes_; }

 private:
  Trees trees_;
  Eigen::VectorXd importances_;
  int classes_ = 0;
};

// Gini impurity of (weighted) class counts, eq. 7: 1 − Σ pₖ² (0 for no samples).
double gini_impurity(std::span<const double> counts);

// Fraction of labels equal to their prediction.
double accuracy(std::span<const int> truth, std::span<const int> predicted);

}  // namespace handlab::analysis
