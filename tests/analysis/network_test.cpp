// Dense networks: gradients against finite differences for every activation, problems with a
// known answer (XOR, a linear map), bit-for-bit seeds, shapes refused; VAF against vaf.json.
// (Their JSON: tests/api/network_json_test.cpp.)
#include <gtest/gtest.h>
#include <handlab/analysis/network.h>
#include <handlab/analysis/random.h>

#include <tuple>
#include <vector>

#include "test_data.h"

namespace handlab::analysis {
namespace {

using Net = BasicNetwork<double>;

Net::Matrix random_matrix(Eigen::Index rows, Eigen::Index cols, std::uint64_t seed) {
  Random rng(seed);
  Net::Matrix m(rows, cols);
  for (Eigen::Index i = 0; i < m.size(); ++i) m.data()[i] = rng.uniform(-1.0, 1.0);
  return m;
}

class Gradients : public ::testing::TestWithParam<Activation> {};

TEST_P(Gradients, MatchFiniteDifferencesForEveryWeightAndBias) {
  const Activation a = GetParam();
  const Net net(4, {{5, a}, {3, a}, {2, Activation::linear}}, 11);
  const Net::Matrix x = random_matrix(7, 4, 1), y = random_matrix(7, 2, 2);
  const double l2 = 0.01;
  Net::Gradient g;
  net.loss(x, y, l2, &g);
  const double h = 1e-6;
  for (std::size_t l = 0; l < net.weights.size(); ++l) {
    for (Eigen::Index i = 0; i < net.weights[l].size(); ++i) {
      Net plus = net, minus = net;
      plus.weights[l].data()[i] += h;
      minus.weights[l].data()[i] -= h;
      const double numeric = (plus.loss(x, y, l2) - minus.loss(x, y, l2)) / (2 * h);
      EXPECT_NEAR(g.weights[l].data()[i], numeric, 1e-7 * std::max(1.0, std::abs(numeric)))
          << to_string(a) << " layer " << l << " weight " << i;
    }
    for (Eigen::Index i = 0; i < net.biases[l].size(); ++i) {
      Net plus = net, minus = net;
      plus.biases[l][i] += h;
      minus.biases[l][i] -= h;
      const double numeric = (plus.loss(x, y, l2) - minus.loss(x, y, l2)) / (2 * h);
      EXPECT_NEAR(g.biases[l][i], numeric, 1e-7 * std::max(1.0, std::abs(numeric)))
          << to_string(a) << " layer " << l << " bias " << i;
    }
  }
}

INSTANTIATE_TEST_SUITE_P(EveryActivation, Gradients,
                         ::testing::Values(Activation::linear, Activation::tanh,
                                           Activation::sigmoid, Activation::relu,
                                           Activation::exponential),
                         [](const auto& p) { return to_string(p.param); });

TEST(Network, LearnsXor) {
  Network::Matrix x(4, 2), y(4, 1);
  x << 0, 0, 0, 1, 1, 0, 1, 1;
  y << 0, 1, 1, 0;
  Network net(2, {{8, Activation::tanh}, {1, Activation::sigmoid}}, 3);
  TrainOptions o;
  o.learning_rate = 0.05;
  o.batch = 4;
  o.epochs = 2000;
  net.fit(x, y, o);
  const Network::Matrix p = net.predict(x);
  for (int i = 0; i < 4; ++i) EXPECT_NEAR(p(i, 0), y(i, 0), 0.05) << "row " << i;
}

TEST(Network, LearnsALinearMapExactly) {
  const Net::Matrix x = random_matrix(400, 3, 5);
  Net::Matrix map(3, 2);
  map << 1.5, -0.5, 0.25, 2.0, -1.0, 0.75;
  Net::Matrix y = x * map;
  y.col(0).array() += 0.3;
  Net net(3, {{2, Activation::linear}}, 7);
  TrainOptions o;
  o.learning_rate = 0.01;
  o.batch = 32;
  o.epochs = 400;
  net.fit(x, y, o);
  EXPECT_LT((net.weights[0] - map).cwiseAbs().maxCoeff(), 1e-6);
  EXPECT_NEAR(net.biases[0][0], 0.3, 1e-6);
  EXPECT_LT(mean_squared_error<double>(y, net.predict(x)), 1e-12);
}

TEST(Network, ASeedReproducesTheNetworkBitForBitWhateverTheThreadCount) {
  const Network::Matrix x = random_matrix(1000, 6, 8).cast<float>(),
                        y = random_matrix(1000, 6, 9).cast<float>();
  TrainOptions o;
  o.epochs = 3;
  o.seed = 4;
  const auto train = [&](int threads, std::uint64_t init) {
    Network net(6, {{5, Activation::tanh}, {6, Activation::linear}}, init);
    TrainOptions t = o;
    t.threads = threads;
    const TrainingCurve c = net.fit(x, y, t);
    return std::tuple(net.weights, net.biases, c.loss);
  };
  EXPECT_EQ(train(2, 1), train(2, 1));
  EXPECT_EQ(train(1, 1), train(1, 1));
  EXPECT_NE(std::get<0>(train(2, 1)), std::get<0>(train(2, 2)));
  EXPECT_EQ(train(1, 1), train(2, 1));  // batches of 256 rows: summed in halves either way
  EXPECT_EQ(train(1, 1), train(4, 1));
  o.batch = 40;  // halves of a small batch are not split off
  EXPECT_EQ(train(1, 1), train(2, 1));
}

TEST(Network, BadShapesAreRefused) {
  Net net(3, {{4, Activation::relu}, {2, Activation::exponential}}, 1);
  const Net::Matrix x = random_matrix(5, 3, 3);
  EXPECT_THROW(net.predict(random_matrix(5, 2, 3)), std::invalid_argument);
  Net copy = net;
  EXPECT_THROW(copy.fit(x, random_matrix(4, 2, 1), {}), std::invalid_argument);
}

TEST(Network, OneOfGivenWeightsPredictsWithThemAndRefusesShapesThatDoNotFit) {
  // y = relu(x·W + b) with W = [1 −1; 2 0], b = (0.5, 0): for x = (1, 1), (3.5, 0).
  Net::Matrix w(2, 2);
  w << 1, -1, 2, 0;
  Net::Vector b(2);
  b << 0.5, 0;
  const std::vector<LayerSpec> relu{{2, Activation::relu}};
  const Net net(2, relu, {w}, {b});
  Net::Matrix x(1, 2);
  x << 1, 1;
  const Net::Matrix y = net.predict(x);
  EXPECT_EQ(y(0, 0), 3.5);
  EXPECT_EQ(y(0, 1), 0.0);

  EXPECT_THROW(Net(3, relu, {w}, {b}), std::invalid_argument);  // W has 2 rows, not 3
  EXPECT_THROW(Net(2, relu, {w}, {Net::Vector(3)}), std::invalid_argument);
  EXPECT_THROW(Net(2, relu, {}, {}), std::invalid_argument);  // no weights for the layer
  EXPECT_THROW(Net(2, {{3, Activation::relu}}, {w}, {b}), std::invalid_argument);
}

TEST(Network, SgdAndAdamAreDifferentOptimizersThatBothLearn) {
  const Net::Matrix x = random_matrix(200, 2, 21);
  Net::Matrix w(2, 1);
  w << 0.7, -0.3;
  const Net::Matrix y = x * w;
  TrainOptions o;
  o.epochs = 20;
  o.batch = 20;
  o.learning_rate = 0.05;
  const auto trained = [&](Optimizer optimizer) {
    Net net(2, {{1, Activation::linear}}, 3);
    TrainOptions t = o;
    t.optimizer = optimizer;
    const TrainingCurve c = net.fit(x, y, t);
    EXPECT_LT(c.loss.back(), c.loss.front());
    return net.weights[0];
  };
  EXPECT_NE(trained(Optimizer::sgd), trained(Optimizer::adam));
}

TEST(Network, EarlyStoppingKeepsTheBestEpoch) {
  const Net::Matrix x = random_matrix(300, 2, 10);
  const Net::Matrix y = random_matrix(300, 1, 11);  // noise: validation stops improving soon
  Net net(2, {{30, Activation::tanh}, {1, Activation::linear}}, 2);
  TrainOptions o;
  o.learning_rate = 0.02;
  o.batch = 16;
  o.epochs = 300;
  o.validation_fraction = 0.2;
  o.patience = 5;
  const TrainingCurve c = net.fit(x, y, o);
  EXPECT_LT(c.loss.size(), 300u);
  EXPECT_EQ(c.validation_mse.size(), c.loss.size());
  EXPECT_EQ(c.validation_mse[static_cast<std::size_t>(c.best_epoch - 1)],
            *std::min_element(c.validation_mse.begin(), c.validation_mse.end()));
}

TEST(Vaf, IsTheReferenceVaf) {
  const auto v = test::load_json("vectors/vaf.json");
  const double tol = v.at("tolerance");
  for (const auto& c : v.at("cases")) {
    const auto column = [](const nlohmann::json& j) {
      if (!j[0].is_array()) return Eigen::MatrixXd(test::vector(j));
      Eigen::MatrixXd m(static_cast<Eigen::Index>(j.size()),
                        static_cast<Eigen::Index>(j[0].size()));
      for (std::size_t i = 0; i < j.size(); ++i)
        for (std::size_t k = 0; k < j[0].size(); ++k)
          m(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(k)) = j[i][k];
      return m;
    };
    const Vaf vaf = variance_accounted_for(column(c.at("y")), column(c.at("yhat")));
    if (c.contains("vaf")) {
      EXPECT_NEAR(vaf.total, c.at("vaf").get<double>(), tol) << c.at("name");
    } else {
      EXPECT_NEAR(vaf.total, c.at("vaf_total").get<double>(), tol) << c.at("name");
      for (std::size_t k = 0; k < vaf.per_column.size(); ++k)
        EXPECT_NEAR(vaf.per_column[k], c.at("vaf_per_column")[k].get<double>(), tol);
    }
  }
}

}  // namespace
}  // namespace handlab::analysis
