#include <handlab/analysis/forest.h>
#include <handlab/analysis/random.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <exception>
#include <limits>
#include <mutex>
#include <stdexcept>
#include <thread>

namespace handlab::analysis {
namespace {

// Runs body(i, worker) for i in [0, n) on `workers(n, threads)` threads, each taking the next i;
// the first exception stops the others and is rethrown.
int workers(int n, int threads) { return std::max(1, std::min(threads, n)); }
template <class Body>
void parallel_for(int n, int threads, Body body) {
  std::atomic<int> next{0};
  std::atomic<bool> failed{false};
  std::exception_ptr error;
  std::mutex error_mutex;
  const auto work = [&](int worker) {
    for (int i; !failed && (i = next++) < n;) {
      try {
        body(i, worker);
      } catch (...) {
        std::lock_guard lock(error_mutex);
        if (!error) error = std::current_exception();
        failed = true;
      }
    }
  };
  std::vector<std::jthread> pool;  // joined even if starting one of them throws
  for (int t = 1; t < workers(n, threads); ++t) pool.emplace_back(work, t);
  work(0);
  for (auto& t : pool) t.join();
  if (error) std::rethrow_exception(error);
}

// The features coded into bins, column-major, with the smallest and largest value of each bin:
// 8-bit codes of at most 256 bins, or (exact splits) 32-bit ranks of every distinct value.
template <class Code>
struct Coded {
  Eigen::Index n = 0;
  int p = 0;
  std::vector<Code> code;  // code[f·n + i]
  std::vector<std::vector<float>> lo, hi;
  int bins(int f) const { return static_cast<int>(hi[static_cast<std::size_t>(f)].size()); }
};

template <class Code>
Coded<Code> code_features(const FeatureMatrix& x, std::size_t max_bins, int threads) {
  Coded<Code> c;
  c.n = x.rows();
  c.p = static_cast<int>(x.cols());
  c.code.resize(static_cast<std::size_t>(c.n) * static_cast<std::size_t>(c.p));
  c.lo.resize(static_cast<std::size_t>(c.p));
  c.hi.resize(static_cast<std::size_t>(c.p));
  parallel_for(c.p, threads, [&](int f, int) {
    const auto col = x.col(f);
    std::vector<float> v(col.data(), col.data() + c.n);
    if (!std::all_of(v.begin(), v.end(), [](float a) { return std::isfinite(a); }))
      throw std::invalid_argument("feature " + std::to_string(f) +
                                  " has a value that is not finite");
    std::sort(v.begin(), v.end());
    std::vector<float> distinct;
    std::unique_copy(v.begin(), v.end(), std::back_inserter(distinct));
    auto& hi = c.hi[static_cast<std::size_t>(f)];
    auto& lo = c.lo[static_cast<std::size_t>(f)];
    if (distinct.size() <= max_bins) {
      hi = distinct;
    } else {  // quantile cuts, each an actual value: bin b holds (hi[b−1], hi[b]]
      const auto bins = static_cast<Eigen::Index>(max_bins);
      for (Eigen::Index b = 1; b <= bins; ++b) {
        const float cut = v[static_cast<std::size_t>(b * c.n / bins - 1)];
        if (hi.empty() || cut > hi.back()) hi.push_back(cut);
      }
      if (hi.back() < v.back()) hi.back() = v.back();
    }
    lo.resize(hi.size());
    lo[0] = v.front();
    for (std::size_t b = 1; b < hi.size(); ++b)
      lo[b] = *std::upper_bound(v.begin(), v.end(), hi[b - 1]);
    Code* out = c.code.data() + static_cast<std::size_t>(f) * static_cast<std::size_t>(c.n);
    for (Eigen::Index i = 0; i < c.n; ++i)
      out[i] = static_cast<Code>(std::lower_bound(hi.begin(), hi.end(), col[i]) - hi.begin());
  });
  return c;
}

// scikit-learn's threshold between two consecutive values a < b: their midpoint, or a when the
// midpoint rounds to b.
double midpoint(float a, float b) {
  const double t = static_cast<double>(a) / 2.0 + static_cast<double>(b) / 2.0;
  return t == static_cast<double>(b) || std::isinf(t) ? static_cast<double>(a) : t;
}

// scikit-learn's FEATURE_THRESHOLD: values this close are one value to a split.
constexpr double kFeatureThreshold = 1e-7;

template <class Code>
class TreeBuilder {
 public:
  TreeBuilder(const Coded<Code>& c, std::span<const int> y, int classes, int max_features)
      : c_(c), y_(y), k_(classes), max_features_(max_features) {
    weight_.resize(static_cast<std::size_t>(c.n));
    left_.resize(static_cast<std::size_t>(classes));
  }

  // One tree; adds its (unnormalised) importances to `importance`.
  DecisionTree build(std::uint64_t seed, bool bootstrap, std::vector<double>& importance) {
    Random rng(seed);
    const auto n = static_cast<std::uint32_t>(c_.n);
    std::fill(weight_.begin(), weight_.end(), bootstrap ? 0 : 1);
    if (bootstrap)
      for (std::uint32_t i = 0; i < n; ++i) ++weight_[rng.below(n)];
    rows_.clear();
    for (std::uint32_t i = 0; i < n; ++i)
      if (weight_[i] > 0) rows_.push_back(i);

    DecisionTree tree;
    tree.nodes.emplace_back();
    Pending root{0, 0, static_cast<int>(rows_.size()), std::vector<double>(k_, 0.0),
                 std::vector<bool>(static_cast<std::size_t>(c_.p), false)};
    for (const auto r : rows_) root.counts[static_cast<std::size_t>(y_[r])] += weight_[r];
    std::vector<Pending> stack{std::move(root)};
    while (!stack.empty()) {
      Pending e = std::move(stack.back());
      stack.pop_back();
      double w = 0.0;
      for (const double v : e.counts) w += v;
      const double impurity = gini_impurity(e.counts);
      tree.nodes[static_cast<std::size_t>(e.node)].weight = w;
      tree.nodes[static_cast<std::size_t>(e.node)].impurity = impurity;
      Split s;
      if (e.end - e.begin < 2 || impurity <= std::numeric_limits<double>::epsilon() ||
          !find_split(e, w, rng, s)) {
        auto& leaf = tree.nodes[static_cast<std::size_t>(e.node)];
        leaf.left = static_cast<int>(tree.leaf_mass.size());
        for (int k = 0; k < k_; ++k)
          if (e.counts[static_cast<std::size_t>(k)] > 0)
            tree.leaf_mass.emplace_back(
                k, static_cast<float>(e.counts[static_cast<std::size_t>(k)] / w));
        leaf.right = static_cast<int>(tree.leaf_mass.size());
        continue;
      }
      const Code* code =
          c_.code.data() + static_cast<std::size_t>(s.feature) * static_cast<std::size_t>(c_.n);
      const auto mid = std::partition(rows_.begin() + e.begin, rows_.begin() + e.end,
                                      [&](std::uint32_t r) { return code[r] <= s.bin; });
      Pending left{0, e.begin, static_cast<int>(mid - rows_.begin()), std::vector<double>(k_, 0.0),
                   e.constant};
      for (auto it = rows_.begin() + e.begin; it != mid; ++it)
        left.counts[static_cast<std::size_t>(y_[*it])] += weight_[*it];
      Pending right{0, left.end, e.end, e.counts, std::move(e.constant)};
      double wl = 0.0;
      for (int k = 0; k < k_; ++k) {
        right.counts[static_cast<std::size_t>(k)] -= left.counts[static_cast<std::size_t>(k)];
        wl += left.counts[static_cast<std::size_t>(k)];
      }
      for (const int f : s.new_constants) left.constant[static_cast<std::size_t>(f)] = true;
      for (const int f : s.new_constants) right.constant[static_cast<std::size_t>(f)] = true;
      importance[static_cast<std::size_t>(s.feature)] +=
          w * impurity - wl * gini_impurity(left.counts) - (w - wl) * gini_impurity(right.counts);
      left.node = static_cast<int>(tree.nodes.size());
      right.node = left.node + 1;
      auto& node = tree.nodes[static_cast<std::size_t>(e.node)];
      node.feature = s.feature;
      node.threshold = s.threshold;
      node.left = left.node;
      node.right = right.node;
      tree.nodes.emplace_back();
      tree.nodes.emplace_back();
      stack.push_back(std::move(right));
      stack.push_back(std::move(left));
    }
    return tree;
  }

 private:
  struct Pending {
    int node, begin, end;  // the node's rows: rows_[begin, end)
    std::vector<double> counts;
    std::vector<bool> constant;  // features known to be constant here (from an ancestor)
  };
  // Sort keys of a node's rows: (bin, class, bootstrap count), the bin in the high bits.
  using Key = std::conditional_t<sizeof(Code) == 1, std::uint32_t, std::uint64_t>;
  static constexpr int kBinShift = 8 * static_cast<int>(sizeof(Key) - sizeof(Code));
  struct Split {
    int feature = -1;
    Code bin = 0;  // rows with code ≤ bin go left
    double threshold = 0.0;
    double proxy = -std::numeric_limits<double>::infinity();
    std::vector<int> new_constants;
  };

  // scikit-learn's feature draw: features not known to be constant, in random order, until
  // max_features have been visited and at least one of them was not constant in the node.
  bool find_split(const Pending& e, double w, Random& rng, Split& best) {
    candidates_.clear();
    for (int f = 0; f < c_.p; ++f)
      if (!e.constant[static_cast<std::size_t>(f)]) candidates_.push_back(f);
    double total_sq = 0.0;
    for (const double v : e.counts) total_sq += v * v;
    int visited = 0;
    bool found = false;
    for (std::size_t i = 0; i < candidates_.size(); ++i) {
      if (visited >= max_features_ && found) break;
      const std::size_t j = i + rng.below(static_cast<std::uint32_t>(candidates_.size() - i));
      std::swap(candidates_[i], candidates_[j]);
      const int f = candidates_[i];
      ++visited;
      if (!evaluate(f, e, w, total_sq, best))
        best.new_constants.push_back(f);
      else
        found = true;
    }
    return best.feature >= 0;
  }

  // The best split of feature f in the node into `best` when better; false when the feature
  // is constant in the node (its values within kFeatureThreshold).
  bool evaluate(int f, const Pending& e, double w, double total_sq, Split& best) {
    const int bins = c_.bins(f);
    const Code* code =
        c_.code.data() + static_cast<std::size_t>(f) * static_cast<std::size_t>(c_.n);
    const auto& lo = c_.lo[static_cast<std::size_t>(f)];
    const auto& hi = c_.hi[static_cast<std::size_t>(f)];
    std::fill(left_.begin(), left_.end(), 0.0);
    double sq_left = 0.0, sq_right = total_sq, w_left = 0.0;
    int first = -1, previous = -1, best_bin = -1, best_next = -1;
    double best_proxy = best.proxy;
    // Candidate between bin `previous` (the last one on the left) and bin b, unless their
    // values are one to scikit-learn.
    const auto candidate = [&](int b) {
      if (static_cast<double>(lo[static_cast<std::size_t>(b)]) <=
          static_cast<double>(hi[static_cast<std::size_t>(previous)]) + kFeatureThreshold)
        return;
      const double proxy = sq_left / w_left + sq_right / (w - w_left);
      if (proxy > best_proxy) {
        best_proxy = proxy;
        best_bin = previous;
        best_next = b;
      }
    };
    const auto add = [&](int k, double n) {
      const double l = left_[static_cast<std::size_t>(k)];
      sq_left += n * (2.0 * l + n);
      sq_right += n * (n - 2.0 * (e.counts[static_cast<std::size_t>(k)] - l));
      left_[static_cast<std::size_t>(k)] = l + n;
      w_left += n;
    };
    const auto m = static_cast<std::size_t>(e.end - e.begin);
    const auto cells = static_cast<std::size_t>(bins) * static_cast<std::size_t>(k_);
    if (8 * m >= cells) {  // a class histogram per bin
      if (hist_.size() < cells) hist_.resize(cells);
      std::fill_n(hist_.begin(), cells, 0);
      for (int i = e.begin; i < e.end; ++i) {
        const std::uint32_t r = rows_[static_cast<std::size_t>(i)];
        hist_[static_cast<std::size_t>(code[r]) * static_cast<std::size_t>(k_) +
              static_cast<std::size_t>(y_[r])] += weight_[r];
      }
      for (int b = 0; b < bins; ++b) {
        const int* h = hist_.data() + static_cast<std::size_t>(b) * static_cast<std::size_t>(k_);
        if (std::all_of(h, h + k_, [](int v) { return v == 0; })) continue;
        if (previous >= 0)
          candidate(b);
        else
          first = b;
        for (int k = 0; k < k_; ++k)
          if (h[k] != 0) add(k, h[k]);
        previous = b;
      }
    } else {  // sorted (bin, class, weight) keys
      keys_.clear();
      for (int i = e.begin; i < e.end; ++i) {
        const std::uint32_t r = rows_[static_cast<std::size_t>(i)];
        keys_.push_back(static_cast<Key>(code[r]) << kBinShift | static_cast<Key>(y_[r]) << 16 |
                        weight_[r]);
      }
      std::sort(keys_.begin(), keys_.end());
      for (const Key key : keys_) {
        const int b = static_cast<int>(key >> kBinShift);
        if (b != previous) {
          if (previous >= 0)
            candidate(b);
          else
            first = b;
          previous = b;
        }
        add(static_cast<int>(key >> 16 & 0xFF), static_cast<double>(key & 0xFFFF));
      }
    }
    if (first == previous ||  // one bin
        static_cast<double>(hi[static_cast<std::size_t>(previous)]) <=
            static_cast<double>(lo[static_cast<std::size_t>(first)]) + kFeatureThreshold)
      return false;
    if (best_bin >= 0) {
      best.proxy = best_proxy;
      best.feature = f;
      best.bin = static_cast<Code>(best_bin);
      best.threshold =
          midpoint(hi[static_cast<std::size_t>(best_bin)], lo[static_cast<std::size_t>(best_next)]);
    }
    return true;
  }

  const Coded<Code>& c_;
  std::span<const int> y_;
  int k_, max_features_;
  std::vector<std::uint16_t> weight_;  // bootstrap count of each row
  std::vector<std::uint32_t> rows_;    // the rows in the bag, grouped by node
  std::vector<int> hist_, candidates_;
  std::vector<double> left_;
  std::vector<Key> keys_;
};

// The forest on features coded as Code (see Coded).
template <class Code>
void grow(RandomForest::Trees& trees, std::vector<std::vector<double>>& importance,
          const FeatureMatrix& x, std::span<const int> y, int n_classes, int max_features,
          const ForestOptions& o, const std::function<void(int)>& tree_done) {
  const Coded<Code> coded =
      code_features<Code>(x,
                          o.splits == Splits::exact ? static_cast<std::size_t>(x.rows())
                                                    : static_cast<std::size_t>(o.max_bins),
                          o.threads);
  std::vector<TreeBuilder<Code>> builders;  // one per worker, with its buffers
  for (int w = 0; w < workers(o.trees, o.threads); ++w)
    builders.emplace_back(coded, y, n_classes, max_features);
  std::mutex done_mutex;
  int built = 0;
  std::atomic<bool> stopped{false};  // tree_done threw: no more trees, no more calls
  parallel_for(o.trees, o.threads, [&](int t, int worker) {
    if (stopped) return;
    const auto i = static_cast<std::size_t>(t);
    trees[i] = builders[static_cast<std::size_t>(worker)].build(
        stream_seed(o.seed, static_cast<std::uint64_t>(t)), o.bootstrap, importance[i]);
    if (tree_done) {
      std::lock_guard lock(done_mutex);
      if (stopped) return;
      try {
        tree_done(++built);
      } catch (...) {
        stopped = true;
        throw;
      }
    }
  });
}

}  // namespace

double gini_impurity(std::span<const double> counts) {
  double total = 0.0, sq = 0.0;
  for (const double c : counts) {
    total += c;
    sq += c * c;
  }
  return total > 0.0 ? 1.0 - sq / (total * total) : 0.0;
}

double accuracy(std::span<const int> truth, std::span<const int> predicted) {
  if (truth.size() != predicted.size() || truth.empty())
    throw std::invalid_argument("accuracy needs as many predictions as labels, at least one");
  std::size_t right = 0;
  for (std::size_t i = 0; i < truth.size(); ++i) right += truth[i] == predicted[i];
  return static_cast<double>(right) / static_cast<double>(truth.size());
}

RandomForest RandomForest::fit(const FeatureMatrix& x, std::span<const int> y, int n_classes,
                               const ForestOptions& o, const std::function<void(int)>& tree_done) {
  if (x.rows() < 2 || x.cols() < 1 || static_cast<Eigen::Index>(y.size()) != x.rows())
    throw std::invalid_argument("a forest needs 2 or more samples with a label each");
  if (n_classes < 1 || n_classes > 256 || o.trees < 1 || o.max_bins < 2 || o.max_bins > 256)
    throw std::invalid_argument("a forest needs 1..256 classes, 1 or more trees, 2..256 bins");
  if (x.rows() >= (1 << 24)) throw std::invalid_argument("a forest takes fewer than 2^24 samples");
  for (const int label : y)
    if (label < 0 || label >= n_classes)
      throw std::invalid_argument("label " + std::to_string(label) + " is not in 0.." +
                                  std::to_string(n_classes - 1));
  const int p = static_cast<int>(x.cols());
  const int max_features = std::clamp(
      o.max_features > 0 ? o.max_features : static_cast<int>(std::sqrt(static_cast<double>(p))), 1,
      p);
  RandomForest forest;
  forest.classes_ = n_classes;
  forest.trees_.resize(static_cast<std::size_t>(o.trees));
  std::vector<std::vector<double>> importance(static_cast<std::size_t>(o.trees),
                                              std::vector<double>(static_cast<std::size_t>(p)));
  if (o.splits == Splits::exact)
    grow<std::uint32_t>(forest.trees_, importance, x, y, n_classes, max_features, o, tree_done);
  else
    grow<std::uint8_t>(forest.trees_, importance, x, y, n_classes, max_features, o, tree_done);

  // Each tree's importances normalised, averaged over the trees that split, normalised again.
  forest.importances_ = Eigen::VectorXd::Zero(p);
  for (std::size_t t = 0; t < forest.trees_.size(); ++t) {
    if (forest.trees_[t].nodes.size() <= 1) continue;
    const Eigen::Map<const Eigen::VectorXd> v(importance[t].data(), p);
    if (v.sum() > 0.0) forest.importances_ += v / v.sum();
  }
  if (forest.importances_.sum() > 0.0) forest.importances_ /= forest.importances_.sum();
  return forest;
}

Eigen::MatrixXd RandomForest::predict_proba(const FeatureMatrix& x) const {
  const Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> rows = x;
  Eigen::MatrixXd proba = Eigen::MatrixXd::Zero(x.rows(), classes_);
  for (const DecisionTree& tree : trees_)
    for (Eigen::Index i = 0; i < rows.rows(); ++i) {
      const float* v = rows.row(i).data();
      const DecisionTree::Node* node = tree.nodes.data();
      while (node->feature >= 0)
        node =
            tree.nodes.data() +
            (static_cast<double>(v[node->feature]) <= node->threshold ? node->left : node->right);
      for (int m = node->left; m < node->right; ++m) {
        const auto& [k, fraction] = tree.leaf_mass[static_cast<std::size_t>(m)];
        proba(i, k) += fraction;
      }
    }
  return proba / static_cast<double>(trees_.size());
}

std::vector<int> RandomForest::predict(const FeatureMatrix& x) const {
  const Eigen::MatrixXd proba = predict_proba(x);
  std::vector<int> out(static_cast<std::size_t>(x.rows()));
  for (Eigen::Index i = 0; i < proba.rows(); ++i)
    proba.row(i).maxCoeff(&out[static_cast<std::size_t>(i)]);
  return out;
}

}  // namespace handlab::analysis
