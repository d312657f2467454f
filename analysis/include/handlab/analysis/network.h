#pragma once
// Dense feed-forward networks (SPEC §5–6: the autoencoders and the sensor-reduction network):
// layers with linear, tanh, sigmoid, ReLU or exponential activations, a squared-error loss,
// Adam or plain SGD over seeded mini-batches, optional early stopping on a validation share.
//
// The loss of a batch of n samples is ½·(1/n)·Σᵢ‖ŷᵢ − yᵢ‖² + (l2 / 2n)·Σ‖W‖², scikit-learn's
// MLPRegressor's; the mean squared error (over every element) is reported beside it. Weights
// start as scikit-learn's (Glorot uniform, ±√(6 / (fan_in + fan_out)), ±√(2 / …) before a
// sigmoid). A batch's gradient is summed in two halves, each in a fixed order, on two threads
// or one: a seed gives the same network bit for bit whatever the thread count.
#include <Eigen/Dense>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

namespace handlab::analysis {

enum class Activation { linear, tanh, sigmoid, relu, exponential };
Activation activation_from(const std::string& name);  // throws std::invalid_argument
std::string to_string(Activation a);

struct LayerSpec {
  int units = 1;
  Activation activation = Activation::linear;
};

enum class Optimizer { adam, sgd };

struct TrainOptions {
  Optimizer optimizer = Optimizer::adam;
  double learning_rate = 1e-3;
  double beta1 = 0.9, beta2 = 0.999, epsilon = 1e-8;  // Adam
  double l2 = 0.0;                                    // scikit-learn's alpha
  int batch = 256;
  int epochs = 200;
  std::uint64_t seed = 0;          // shuffling (and the validation share)
  double validation_fraction = 0;  // > 0: early stopping on this share of the rows
  int patience = 10;               // epochs without improvement before stopping
  int threads = 2;
};

struct TrainingCurve {
  std::vector<double> loss;            // per epoch: mean batch loss
  std::vector<double> validation_mse;  // per epoch, with early stopping
  int best_epoch = 0;                  // 1-based; the weights kept
};

template <class S>
class BasicNetwork {
 public:
  using Matrix = Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic>;  // rows: samples
  using Vector = Eigen::Matrix<S, Eigen::Dynamic, 1>;

  BasicNetwork() = default;
  // Layers after the input, the last being the output; weights drawn from `seed`.
  BasicNetwork(int inputs, std::vector<LayerSpec> layers, std::uint64_t seed);
  // A network of given weights (a stored one): layer l's weights are (units of l − 1) × (units of
  // l), its biases units of l. Throws std::invalid_argument when a count or a shape does not fit
  // the layers. (api/network_json.h reads and writes networks as JSON.)
  BasicNetwork(int inputs, std::vector<LayerSpec> layers, std::vector<Matrix> weights,
               std::vector<Vector> biases);

  int inputs() const { return inputs_; }
  int outputs() const { return layers_.empty() ? inputs_ : layers_.back().units; }
  const std::vector<LayerSpec>& layers() const { return layers_; }

  Matrix predict(const Matrix& x) const;
  // The same into `out`, whose memory is reused when it has the right size already (Fig. 15's
  // curves predict the whole training set after every epoch). In blocks of rows, so that each
  // layer's activations stay in cache; each row's numbers are the same either way.
  void predict(const Matrix& x, Matrix& out) const;
  // The loss of (x, y) and its gradient with respect to every weight and bias.
  struct Gradient {
    std::vector<Matrix> weights;
    std::vector<Vector> biases;
  };
  double loss(const Matrix& x, const Matrix& y, double l2, Gradient* gradient = nullptr) const;

  // Trains on (x, y); epoch_done(epoch, loss) after each epoch may throw to stop (rethrown).
  TrainingCurve fit(const Matrix& x, const Matrix& y, const TrainOptions& options,
                    const std::function<void(int, double)>& epoch_done = {});

  std::vector<Matrix> weights;  // layer l: (units of l − 1) × (units of l)
  std::vector<Vector> biases;
  std::uint64_t seed = 0;
  TrainingCurve training;  // of the last fit

 private:
  int inputs_ = 0;
  std::vector<LayerSpec> layers_;
};

using Network = BasicNetwork<float>;  // trained in single precision, as PyTorch does

// Mean squared error over every element.
template <class S>
double mean_squared_error(const Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic>& y,
                          const Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic>& y_hat) {
  return static_cast<double>((y - y_hat).squaredNorm()) / static_cast<double>(y.size());
}

// Variance accounted for (eq. 8), population variances: per column, and the variance-weighted
// total 1 − Σ var(eₖ) / Σ var(yₖ), in percent.
struct Vaf {
  std::vector<double> per_column;
  double total = 0;
};
Vaf variance_accounted_for(const Eigen::MatrixXd& y, const Eigen::MatrixXd& y_hat);

}  // namespace handlab::analysis
