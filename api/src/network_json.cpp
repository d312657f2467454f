#include <handlab/api/network_json.h>

#include <cstdint>
#include <stdexcept>
#include <vector>

namespace handlab::api {

template <class S>
nlohmann::json network_to_json(const analysis::BasicNetwork<S>& net) {
  nlohmann::json layers = nlohmann::json::array();
  for (std::size_t l = 0; l < net.layers().size(); ++l) {
    const Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> w = net.weights[l];
    const auto& b = net.biases[l];
    layers.push_back({{"units", net.layers()[l].units},
                      {"activation", analysis::to_string(net.layers()[l].activation)},
                      {"weights", std::vector<double>(w.data(), w.data() + w.size())},
                      {"biases", std::vector<double>(b.data(), b.data() + b.size())}});
  }
  return {{"inputs", net.inputs()},
          {"layers", std::move(layers)},
          {"seed", net.seed},
          {"normalisation", "none"},
          {"training",
           {{"loss", net.training.loss},
            {"validation_mse", net.training.validation_mse},
            {"best_epoch", net.training.best_epoch}}}};
}

template <class S>
analysis::BasicNetwork<S> network_from_json(const nlohmann::json& j) {
  using Net = analysis::BasicNetwork<S>;
  const int inputs = j.at("inputs");
  std::vector<analysis::LayerSpec> specs;
  std::vector<typename Net::Matrix> weights;
  std::vector<typename Net::Vector> biases;
  int fan_in = inputs;
  for (const auto& l : j.at("layers")) {
    const analysis::LayerSpec spec{l.at("units").get<int>(),
                                   analysis::activation_from(l.at("activation"))};
    const auto w = l.at("weights").get<std::vector<double>>();
    const auto b = l.at("biases").get<std::vector<double>>();
    if (w.size() != static_cast<std::size_t>(fan_in * spec.units) ||
        b.size() != static_cast<std::size_t>(spec.units))
      throw std::invalid_argument("a layer's weights do not match its units");
    weights.push_back(
        Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
            w.data(), fan_in, spec.units)
            .template cast<S>());
    biases.push_back(Eigen::Map<const Eigen::VectorXd>(b.data(), spec.units).template cast<S>());
    specs.push_back(spec);
    fan_in = spec.units;
  }
  Net net(inputs, std::move(specs), std::move(weights), std::move(biases));
  net.seed = j.value("seed", std::uint64_t{0});
  if (j.contains("training")) {
    const auto& t = j.at("training");
    net.training = {t.value("loss", std::vector<double>{}),
                    t.value("validation_mse", std::vector<double>{}), t.value("best_epoch", 0)};
  }
  return net;
}

template nlohmann::json network_to_json(const analysis::BasicNetwork<float>&);
template nlohmann::json network_to_json(const analysis::BasicNetwork<double>&);
template analysis::BasicNetwork<float> network_from_json<float>(const nlohmann::json&);
template analysis::BasicNetwork<double> network_from_json<double>(const nlohmann::json&);

}  // namespace handlab::api
