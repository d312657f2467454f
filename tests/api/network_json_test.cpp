// A network as JSON (api/network_json.h): the round trip, the shape written, bad shapes refused.
#include <gtest/gtest.h>
#include <handlab/analysis/random.h>
#include <handlab/api/network_json.h>

#include <stdexcept>

namespace handlab::api {
namespace {

using JsonNet = analysis::BasicNetwork<double>;

JsonNet::Matrix json_net_matrix(Eigen::Index rows, Eigen::Index cols, std::uint64_t seed) {
  analysis::Random rng(seed);
  JsonNet::Matrix m(rows, cols);
  for (Eigen::Index i = 0; i < m.size(); ++i) m.data()[i] = rng.uniform(-1.0, 1.0);
  return m;
}

TEST(NetworkJson, RoundTripsWithItsSeedAndTrainingCurve) {
  JsonNet net(3, {{4, analysis::Activation::relu}, {2, analysis::Activation::exponential}}, 1);
  const JsonNet::Matrix x = json_net_matrix(5, 3, 3);
  analysis::TrainOptions o;
  o.epochs = 2;
  o.batch = 2;
  net.fit(x, json_net_matrix(5, 2, 4).cwiseAbs(), o);
  const JsonNet back = network_from_json<double>(network_to_json(net));
  EXPECT_EQ(net.predict(x), back.predict(x));
  EXPECT_EQ(network_to_json(back), network_to_json(net));
  EXPECT_EQ(back.seed, 1u);
  EXPECT_EQ(back.training.loss.size(), 2u);
  EXPECT_EQ(back.training.loss, net.training.loss);

  // Single precision (the jobs' networks) reads back as written, and into double.
  analysis::Network single(3, {{2, analysis::Activation::tanh}}, 7);
  const nlohmann::json j = network_to_json(single);
  EXPECT_EQ(network_to_json(network_from_json<float>(j)), j);
  EXPECT_EQ(network_from_json<double>(j).weights[0], single.weights[0].cast<double>());
}

TEST(NetworkJson, WritesWeightsRowMajorBesideItsLayers) {
  JsonNet::Matrix w(2, 3);
  w << 1, 2, 3, 4, 5, 6;  // inputs × units
  JsonNet::Vector b(3);
  b << -1, -2, -3;
  const JsonNet net(2, {{3, analysis::Activation::sigmoid}}, {w}, {b});
  const nlohmann::json j = network_to_json(net);
  EXPECT_EQ(j.at("inputs"), 2);
  EXPECT_EQ(j.at("normalisation"), "none");
  ASSERT_EQ(j.at("layers").size(), 1u);
  const nlohmann::json& layer = j.at("layers")[0];
  EXPECT_EQ(layer.at("units"), 3);
  EXPECT_EQ(layer.at("activation"), "sigmoid");
  EXPECT_EQ(layer.at("weights"), nlohmann::json::parse("[1, 2, 3, 4, 5, 6]"));
  EXPECT_EQ(layer.at("biases"), nlohmann::json::parse("[-1, -2, -3]"));
  // Without seed and training: their defaults.
  const nlohmann::json bare = {{"inputs", 2}, {"layers", j.at("layers")}};
  const JsonNet read = network_from_json<double>(bare);
  EXPECT_EQ(read.seed, 0u);
  EXPECT_TRUE(read.training.loss.empty());
  EXPECT_EQ(read.weights[0], w);
}

TEST(NetworkJson, BadShapesAndActivationsAreRefused) {
  const JsonNet net(3, {{4, analysis::Activation::relu}, {2, analysis::Activation::linear}}, 1);
  nlohmann::json bad = network_to_json(net);
  bad["layers"][0]["units"] = 5;
  EXPECT_THROW(network_from_json<double>(bad), std::invalid_argument);
  bad = network_to_json(net);
  bad["layers"][1]["biases"].push_back(0.0);
  EXPECT_THROW(network_from_json<double>(bad), std::invalid_argument);
  bad = network_to_json(net);
  bad["layers"][1]["activation"] = "softmax";
  EXPECT_THROW(network_from_json<double>(bad), std::invalid_argument);
  bad = network_to_json(net);
  bad.erase("inputs");
  EXPECT_THROW(network_from_json<double>(bad), nlohmann::json::exception);
}

}  // namespace
}  // namespace handlab::api
