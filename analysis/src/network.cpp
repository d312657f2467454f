#include <handlab/analysis/network.h>
#include <handlab/analysis/numerics.h>
#include <handlab/analysis/random.h>

#include <barrier>
#include <cmath>
#include <exception>
#include <limits>
#include <numeric>
#include <stdexcept>
#include <thread>

namespace handlab::analysis {
namespace {

constexpr std::pair<Activation, const char*> kActivations[] = {
    {Activation::linear, "linear"},
    {Activation::tanh, "tanh"},
    {Activation::sigmoid, "sigmoid"},
    {Activation::relu, "relu"},
    {Activation::exponential, "exponential"}};

template <class M>
void activate(Activation a, M& z) {
  using S = typename M::Scalar;
  switch (a) {
    case Activation::linear:
      break;
    case Activation::tanh:
      z = z.array().tanh();
      break;
    case Activation::sigmoid:
      z = (S(1) + (-z.array()).exp()).inverse();
      break;
    case Activation::relu:
      z = z.array().max(S(0));
      break;
    case Activation::exponential:
      z = z.array().exp();
      break;
  }
}

// delta ⊙ f′, with f′ written through the activation's output a.
template <class M>
void times_derivative(Activation f, const M& a, M& delta) {
  using S = typename M::Scalar;
  switch (f) {
    case Activation::linear:
      break;
    case Activation::tanh:
      delta.array() *= S(1) - a.array().square();
      break;
    case Activation::sigmoid:
      delta.array() *= a.array() * (S(1) - a.array());
      break;
    case Activation::relu:
      delta.array() *= (a.array() > S(0)).template cast<S>();
      break;
    case Activation::exponential:
      delta.array() *= a.array();
      break;
  }
}

}  // namespace

Activation activation_from(const std::string& name) {
  for (const auto& [a, n] : kActivations)
    if (name == n) return a;
  throw std::invalid_argument("unknown activation '" + name + "'");
}

std::string to_string(Activation a) {
  for (const auto& [x, n] : kActivations)
    if (x == a) return n;
  return "?";
}

template <class S>
BasicNetwork<S>::BasicNetwork(int inputs, std::vector<LayerSpec> layers, std::uint64_t s)
    : seed(s), inputs_(inputs), layers_(std::move(layers)) {
  if (inputs < 1 || layers_.empty())
    throw std::invalid_argument("a network needs inputs and layers");
  Random rng(s);
  int fan_in = inputs;
  for (const LayerSpec& l : layers_) {
    if (l.units < 1) throw std::invalid_argument("a layer needs 1 or more units");
    const double bound = std::sqrt((l.activation == Activation::sigmoid ? 2.0 : 6.0) /
                                   static_cast<double>(fan_in + l.units));
    Matrix w(fan_in, l.units);
    Vector b(l.units);
    for (Eigen::Index i = 0; i < w.size(); ++i)
      w.data()[i] = static_cast<S>(rng.uniform(-bound, bound));
    for (Eigen::Index i = 0; i < b.size(); ++i) b[i] = static_cast<S>(rng.uniform(-bound, bound));
    weights.push_back(std::move(w));
    biases.push_back(std::move(b));
    fan_in = l.units;
  }
}

template <class S>
BasicNetwork<S>::BasicNetwork(int inputs, std::vector<LayerSpec> layers, std::vector<Matrix> w,
                              std::vector<Vector> b)
    : weights(std::move(w)), biases(std::move(b)), inputs_(inputs), layers_(std::move(layers)) {
  if (weights.size() != layers_.size() || biases.size() != layers_.size())
    throw std::invalid_argument("a network needs weights and biases for each of its layers");
  Eigen::Index fan_in = inputs_;
  for (std::size_t l = 0; l < layers_.size(); ++l) {
    const Eigen::Index units = layers_[l].units;
    if (weights[l].rows() != fan_in || weights[l].cols() != units || biases[l].size() != units)
      throw std::invalid_argument("a layer's weights do not match its units");
    fan_in = units;
  }
}

template <class S>
typename BasicNetwork<S>::Matrix BasicNetwork<S>::predict(const Matrix& x) const {
  Matrix out;
  predict(x, out);
  return out;
}

template <class S>
void BasicNetwork<S>::predict(const Matrix& x, Matrix& out) const {
  if (x.cols() != inputs_)
    throw std::invalid_argument("the network takes " + std::to_string(inputs_) + " inputs");
  constexpr Eigen::Index kBlock = 1024;
  out.resize(x.rows(), layers_.back().units);  // kept when it has that size already
  std::vector<Matrix> a(layers_.size() + 1);
  for (Eigen::Index begin = 0; begin < x.rows(); begin += kBlock) {
    const Eigen::Index n = std::min(kBlock, x.rows() - begin);
    a[0] = x.middleRows(begin, n);
    for (std::size_t l = 0; l < layers_.size(); ++l) {
      a[l + 1].noalias() = a[l] * weights[l];
      a[l + 1].rowwise() += biases[l].transpose();
      activate(layers_[l].activation, a[l + 1]);
    }
    out.middleRows(begin, n) = a.back();
  }
}

namespace {

// Forward and backward over rows [begin, end) of a batch of n: the data part of the loss
// (½·Σ‖ŷ − y‖² / n) and its gradient, added to g.
template <class Net, class X, class G>
double backprop(const Net& net, const X& x, const X& y, Eigen::Index begin, Eigen::Index end,
                double n, G& g) {
  using S = typename X::Scalar;
  using M = Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic>;
  const auto& layers = net.layers();
  std::vector<M> a(layers.size() + 1);
  a[0] = x.middleRows(begin, end - begin);
  for (std::size_t l = 0; l < layers.size(); ++l) {
    a[l + 1] = a[l] * net.weights[l];
    a[l + 1].rowwise() += net.biases[l].transpose();
    activate(layers[l].activation, a[l + 1]);
  }
  M delta = a.back() - y.middleRows(begin, end - begin);
  const double loss = 0.5 * static_cast<double>(delta.squaredNorm()) / n;
  delta /= static_cast<S>(n);
  for (std::size_t l = layers.size(); l-- > 0;) {
    times_derivative(layers[l].activation, a[l + 1], delta);
    g.weights[l].noalias() += a[l].transpose() * delta;
    g.biases[l] += delta.colwise().sum().transpose();
    if (l > 0) delta = delta * net.weights[l].transpose();
  }
  return loss;
}

template <class Net, class G>
void zero_like(const Net& net, G& g) {
  g.weights.resize(net.weights.size());
  g.biases.resize(net.biases.size());
  for (std::size_t l = 0; l < net.weights.size(); ++l) {
    g.weights[l].setZero(net.weights[l].rows(), net.weights[l].cols());
    g.biases[l].setZero(net.biases[l].size());
  }
}

template <class Net>
double l2_term(const Net& net, double l2, double n) {
  double sq = 0;
  for (const auto& w : net.weights) sq += static_cast<double>(w.squaredNorm());
  return 0.5 * l2 * sq / n;
}

}  // namespace

template <class S>
double BasicNetwork<S>::loss(const Matrix& x, const Matrix& y, double l2,
                             Gradient* gradient) const {
  Gradient local;
  Gradient& g = gradient ? *gradient : local;
  zero_like(*this, g);
  const auto n = static_cast<double>(x.rows());
  const double data = backprop(*this, x, y, 0, x.rows(), n, g);
  for (std::size_t l = 0; l < weights.size(); ++l)
    g.weights[l] += static_cast<S>(l2 / n) * weights[l];
  return data + l2_term(*this, l2, n);
}

template <class S>
TrainingCurve BasicNetwork<S>::fit(const Matrix& x, const Matrix& y, const TrainOptions& o,
                                   const std::function<void(int, double)>& epoch_done) {
  if (x.rows() != y.rows() || x.cols() != inputs_ || y.cols() != outputs() || x.rows() < 1)
    throw std::invalid_argument("training needs one target row of " + std::to_string(outputs()) +
                                " values per input row of " + std::to_string(inputs_));
  if (o.batch < 1 || o.epochs < 0 || !(o.learning_rate > 0))
    throw std::invalid_argument("training needs a batch of 1 or more and a positive learning rate");
  const bool adam = o.optimizer == Optimizer::adam;

  // The validation share (early stopping) is a seeded draw of rows, fixed for the run.
  std::vector<Eigen::Index> rows(static_cast<std::size_t>(x.rows()));
  std::iota(rows.begin(), rows.end(), 0);
  Random rng(o.seed);
  Matrix xv, yv;
  if (o.validation_fraction > 0) {
    for (std::size_t i = rows.size(); i > 1; --i)
      std::swap(rows[i - 1], rows[rng.below(static_cast<std::uint32_t>(i))]);
    const auto nv = static_cast<std::size_t>(
        std::ceil(o.validation_fraction * static_cast<double>(rows.size())));
    if (nv >= rows.size())
      throw std::invalid_argument("the validation share leaves nothing to train on");
    const std::vector<Eigen::Index> held(rows.end() - static_cast<std::ptrdiff_t>(nv), rows.end());
    rows.resize(rows.size() - nv);
    std::sort(rows.begin(), rows.end());
    xv = x(held, Eigen::all);
    yv = y(held, Eigen::all);
  }

  Gradient m, v, g[2];
  zero_like(*this, m);
  zero_like(*this, v);
  zero_like(*this, g[0]);
  zero_like(*this, g[1]);
  // Rows are gathered into batches from row-major copies: one contiguous read per sample.
  using Rows = Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  const Rows xr = x, yr = y;
  Rows xb, yb;
  double half_loss[2] = {0, 0};
  Eigen::Index split = 0, batch_rows = 0;
  TrainingCurve curve;
  std::vector<Matrix> best_w = weights;
  std::vector<Vector> best_b = biases;
  double best_val = std::numeric_limits<double>::infinity();
  int since_best = 0, step = 0;

  // The second half of each batch runs on a worker between two barrier phases; nothing that can
  // throw comes between its start and the try that joins it.
  const bool parallel = o.threads > 1;
  bool stop = false;
  std::exception_ptr worker_error;
  std::barrier sync(parallel ? 2 : 1);
  std::thread worker;
  if (parallel)
    worker = std::thread([&] {
      for (;;) {
        sync.arrive_and_wait();
        if (stop) return;
        try {
          half_loss[1] =
              backprop(*this, xb, yb, split, batch_rows, static_cast<double>(batch_rows), g[1]);
        } catch (...) {
          worker_error = std::current_exception();
        }
        sync.arrive_and_wait();
      }
    });
  const auto finish = [&] {
    if (!parallel) return;
    stop = true;
    sync.arrive_and_wait();
    worker.join();
  };

  try {
    for (int epoch = 1; epoch <= o.epochs; ++epoch) {
      for (std::size_t i = rows.size(); i > 1; --i)
        std::swap(rows[i - 1], rows[rng.below(static_cast<std::uint32_t>(i))]);
      double total = 0;
      for (std::size_t start = 0; start < rows.size(); start += static_cast<std::size_t>(o.batch)) {
        const std::size_t end = std::min(rows.size(), start + static_cast<std::size_t>(o.batch));
        batch_rows = static_cast<Eigen::Index>(end - start);
        xb.resize(batch_rows, xr.cols());
        yb.resize(batch_rows, yr.cols());
        for (Eigen::Index i = 0; i < batch_rows; ++i) {
          xb.row(i) = xr.row(rows[start + static_cast<std::size_t>(i)]);
          yb.row(i) = yr.row(rows[start + static_cast<std::size_t>(i)]);
        }
        const double n = static_cast<double>(batch_rows);
        for (int h = 0; h < 2; ++h) zero_like(*this, g[h]);
        // A batch of 64 rows or more is summed in two halves whatever the thread count (on
        // two threads, or one after the other), so that one and two threads give the same
        // bits; halves of a smaller batch are not worth a hand-over between threads.
        const bool halves = batch_rows >= 64, both = parallel && halves;
        split = halves ? batch_rows / 2 : batch_rows;
        if (both) sync.arrive_and_wait();
        std::exception_ptr mine;  // the worker's half is awaited before anything is rethrown
        try {
          half_loss[0] = backprop(*this, xb, yb, 0, split, n, g[0]);
          if (!both)
            half_loss[1] = halves ? backprop(*this, xb, yb, split, batch_rows, n, g[1]) : 0;
        } catch (...) {
          mine = std::current_exception();
        }
        if (both) sync.arrive_and_wait();
        if (mine) std::rethrow_exception(mine);
        if (worker_error) std::rethrow_exception(worker_error);
        total += (half_loss[0] + half_loss[1] + l2_term(*this, o.l2, n)) * n;
        ++step;
        const double c1 = 1.0 - std::pow(o.beta1, step), c2 = 1.0 - std::pow(o.beta2, step);
        for (std::size_t l = 0; l < weights.size(); ++l) {
          const auto update = [&](auto& param, auto& grad0, auto& grad1, auto& mm, auto& vv,
                                  double decay) {
            auto grad = (grad0 + grad1 + static_cast<S>(decay) * param).eval();
            if (!adam) {
              param -= static_cast<S>(o.learning_rate) * grad;
              return;
            }
            mm = static_cast<S>(o.beta1) * mm + static_cast<S>(1 - o.beta1) * grad;
            vv = static_cast<S>(o.beta2) * vv + static_cast<S>(1 - o.beta2) * grad.cwiseAbs2();
            param.array() -= static_cast<S>(o.learning_rate) * (mm.array() / static_cast<S>(c1)) /
                             ((vv.array() / static_cast<S>(c2)).sqrt() + static_cast<S>(o.epsilon));
          };
          update(weights[l], g[0].weights[l], g[1].weights[l], m.weights[l], v.weights[l],
                 o.l2 / n);
          update(biases[l], g[0].biases[l], g[1].biases[l], m.biases[l], v.biases[l], 0.0);
        }
      }
      curve.loss.push_back(total / static_cast<double>(rows.size()));
      if (epoch_done) epoch_done(epoch, curve.loss.back());
      if (o.validation_fraction > 0) {
        const double mse = mean_squared_error<S>(yv, predict(xv));
        curve.validation_mse.push_back(mse);
        if (mse < best_val) {
          best_val = mse;
          best_w = weights;
          best_b = biases;
          curve.best_epoch = epoch;
          since_best = 0;
        } else if (++since_best >= o.patience) {
          break;
        }
      } else {
        curve.best_epoch = epoch;
      }
    }
  } catch (...) {
    finish();
    throw;
  }
  finish();
  if (o.validation_fraction > 0 && curve.best_epoch > 0) {
    weights = std::move(best_w);
    biases = std::move(best_b);
  }
  training = curve;
  return curve;
}

template class BasicNetwork<float>;
template class BasicNetwork<double>;

Vaf variance_accounted_for(const Eigen::MatrixXd& y, const Eigen::MatrixXd& y_hat) {
  if (y.rows() != y_hat.rows() || y.cols() != y_hat.cols() || y.rows() < 1)
    throw std::invalid_argument("VAF needs predictions of the same shape as the targets");
  // Per column, in two passes over contiguous memory (Eigen's rowwise-minus-colwise-mean
  // expression is several times slower, and Fig. 15's curves call this after every epoch).
  const auto variance = [](const auto& column) { return (column - column.mean()).square().mean(); };
  Eigen::ArrayXd vy(y.cols()), ve(y.cols());
  for (Eigen::Index c = 0; c < y.cols(); ++c) {
    vy[c] = variance(y.col(c).array());
    ve[c] = variance(y.col(c).array() - y_hat.col(c).array());
  }
  Vaf out;
  for (Eigen::Index c = 0; c < y.cols(); ++c)
    out.per_column.push_back((1.0 - ve[c] / vy[c]) * 100.0);
  out.total = (1.0 - ve.sum() / vy.sum()) * 100.0;
  return out;
}

}  // namespace handlab::analysis
