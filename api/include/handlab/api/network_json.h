#pragma once
// A dense network (analysis/network.h) as JSON, the shape a job's result stores it in
// (autoencoder's keep_models, sensor-reduction's model):
//   {"inputs": n, "layers": [{"units", "activation", "weights", "biases"}, …], "seed",
//    "normalisation": "none", "training": {"loss", "validation_mse", "best_epoch"}}
// with each layer's weights W (inputs × units) row-major, as doubles. normalisation "none": the
// inputs go in as given.
#include <handlab/analysis/network.h>

#include <nlohmann/json.hpp>

namespace handlab::api {

// Architecture, weights, seed, normalisation and the last fit's training curve.
template <class S>
nlohmann::json network_to_json(const analysis::BasicNetwork<S>& net);

// The network network_to_json wrote ("seed" and "training" optional). Throws
// std::invalid_argument when a layer's weights or biases do not match its units or an activation
// is unknown, nlohmann::json's exceptions when a key is missing or of the wrong type.
template <class S>
analysis::BasicNetwork<S> network_from_json(const nlohmann::json& j);

}  // namespace handlab::api
