// The learned models on paper-size data, for bench/run to set beside scikit-learn (and PyTorch)
// doing the same on the same matrices.
//   learning_bench DIR   simulates a paper-size study (untimed: 4 participants × 36 movements ×
//                        3 trials × 5 s at 100 Hz = 216 000 frames, each movement a posture held
//                        by every participant in their own way), makes the exponential maps of
//                        its 5 Hz filtered joints as the learned jobs do, and writes them to
//                        DIR/learn/ for the reference script; then times the random forest (100
//                        trees, both cores; binned and exact splits) on every row, and its
//                        accuracy fitted on the trial split; an epoch of the deep quaternion
//                        autoencoder; and the sensor-reduction network. Prints JSON.
#include <handlab/analysis/forest.h>
#include <handlab/analysis/network.h>
#include <handlab/analysis/pca.h>
#include <handlab/analysis/simulator.h>
#include <handlab/api/jobs.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <iostream>

#include "study.h"

namespace {

using namespace handlab;

template <class T>
void write(const std::filesystem::path& path, const std::vector<T>& v) {
  std::ofstream out(path, std::ios::binary);
  out.write(reinterpret_cast<const char*>(v.data()),
            static_cast<std::streamsize>(v.size() * sizeof(T)));
}

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

nlohmann::json forest_bench(const api::LearningSet& set, const analysis::FeatureMatrix& x,
                            analysis::Splits splits) {
  const auto n = x.rows();
  analysis::ForestOptions o;  // 100 trees, √45 features per split, seed 0
  o.threads = 2;
  o.splits = splits;
  const int classes = static_cast<int>(set.movements.size());
  auto t0 = std::chrono::steady_clock::now();
  const auto all = analysis::RandomForest::fit(x, set.movement, classes, o);
  const double fit_seconds = seconds_since(t0);

  std::vector<Eigen::Index> train_rows, test_rows;
  std::vector<int> y_train, y_test;
  for (Eigen::Index i = 0; i < n; ++i) {
    (set.test[static_cast<std::size_t>(i)] ? test_rows : train_rows).push_back(i);
    (set.test[static_cast<std::size_t>(i)] ? y_test : y_train)
        .push_back(set.movement[static_cast<std::size_t>(i)]);
  }
  const analysis::FeatureMatrix x_train = x(train_rows, Eigen::all),
                                x_test = x(test_rows, Eigen::all);
  t0 = std::chrono::steady_clock::now();
  const auto split = analysis::RandomForest::fit(x_train, y_train, classes, o);
  const double split_seconds = seconds_since(t0);
  std::size_t nodes = 0;
  for (const auto& t : all.trees()) nodes += t.nodes.size();
  return {{"fit_seconds", fit_seconds},
          {"nodes", nodes},
          {"split_fit_seconds", split_seconds},
          {"train_rows", train_rows.size()},
          {"test_rows", test_rows.size()},
          {"accuracy", analysis::accuracy(y_test, split.predict(x_test))}};
}

// Every frame's 15 joint quaternions hemispherised against the joints' Markley means (60 values),
// the quaternion autoencoders' input.
analysis::Network::Matrix hemispherised(const std::vector<analysis::Quats>& joints) {
  Eigen::Index rows = 0;
  for (const auto& q : joints) rows += q.rows();
  analysis::Quats all(rows, 4);
  Eigen::Index at = 0;
  for (const auto& q : joints) {
    all.middleRows(at, q.rows()) = q;
    at += q.rows();
  }
  const analysis::ExpmapFeatures f = analysis::expmap_features(all);
  analysis::Network::Matrix out(rows / analysis::kJoints, 4 * analysis::kJoints);
  for (Eigen::Index i = 0; i < out.rows(); ++i)
    for (int j = 0; j < analysis::kJoints; ++j) {
      analysis::Quat v = all.row(i * analysis::kJoints + j).transpose();
      if (v.dot(f.mu[static_cast<std::size_t>(j)]) < 0) v = -v;
      out.row(i).segment<4>(4 * j) = v.cast<float>().transpose();
    }
  return out;
}

// The deep quaternion autoencoder 60-40-20-3-20-40-60 (tanh hidden, linear bottleneck and
// output), Adam lr 1e-3, batch 256: the fastest of 3 epochs, and the mean squared error after them.
nlohmann::json autoencoder_bench(const analysis::Network::Matrix& x) {
  using analysis::Activation;
  analysis::Network net(60,
                        {{40, Activation::tanh},
                         {20, Activation::tanh},
                         {3, Activation::linear},
                         {20, Activation::tanh},
                         {40, Activation::tanh},
                         {60, Activation::linear}},
                        0);
  analysis::TrainOptions o;
  o.epochs = 3;
  std::vector<double> epoch_seconds;
  auto t0 = std::chrono::steady_clock::now();
  net.fit(x, x, o, [&](int, double) {
    epoch_seconds.push_back(seconds_since(t0));
    t0 = std::chrono::steady_clock::now();
  });
  return {{"epoch_seconds", *std::min_element(epoch_seconds.begin(), epoch_seconds.end())},
          {"epochs", o.epochs},
          {"mse", analysis::mean_squared_error<float>(x, net.predict(x))}};
}

// The sensor-reduction network on the paper's six joints (20 sigmoid units, Adam lr 0.01,
// batch 256, alpha 1e-4) trained for 30 epochs on the trial split: time and test MSE.
nlohmann::json sensor_net_bench(const api::LearningSet& set) {
  std::vector<Eigen::Index> in, out, train, test;
  for (int j = 0; j < analysis::kJoints; ++j) {
    const std::string_view name = analysis::kJointTable[static_cast<std::size_t>(j)].name;
    const bool input = name == "T_IP" || name == "I_MCP" || name == "I_PIP" || name == "M_MCP" ||
                       name == "L_MCP" || name == "L_PIP";
    for (int k = 0; k < 3; ++k) (input ? in : out).push_back(3 * j + k);
  }
  for (std::size_t i = 0; i < set.test.size(); ++i)
    (set.test[i] ? test : train).push_back(static_cast<Eigen::Index>(i));
  const analysis::Network::Matrix x_train = set.x(train, in).cast<float>(),
                                  y_train = set.x(train, out).cast<float>(),
                                  x_test = set.x(test, in).cast<float>(),
                                  y_test = set.x(test, out).cast<float>();
  analysis::Network net(static_cast<int>(in.size()),
                        {{20, analysis::Activation::sigmoid},
                         {static_cast<int>(out.size()), analysis::Activation::linear}},
                        0);
  analysis::TrainOptions o;
  o.learning_rate = 0.01;
  o.l2 = 1e-4;
  o.epochs = 30;
  const auto t0 = std::chrono::steady_clock::now();
  net.fit(x_train, y_train, o);
  const double seconds = seconds_since(t0);
  return {{"fit_seconds", seconds},
          {"epochs", o.epochs},
          {"test_mse", analysis::mean_squared_error<float>(y_test, net.predict(x_test))}};
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::cerr << "usage: learning_bench DIR\n";
    return 2;
  }
  const std::filesystem::path dir = argv[1];
  const api::JobInput input = bench::simulated_study();
  const auto joints = api::job_joints(input, 5.0, {}, 1.0);
  const api::LearningSet set = api::learning_set(input, joints, "trial", 0.2, 0);

  const auto n = set.x.rows();
  const analysis::FeatureMatrix x = set.x.cast<float>();
  std::filesystem::create_directories(dir / "learn");
  {
    const Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> rows = x;
    write(dir / "learn" / "x.f32", std::vector<float>(rows.data(), rows.data() + rows.size()));
  }
  std::vector<std::int32_t> y(set.movement.begin(), set.movement.end());
  std::vector<std::uint8_t> test(set.test.begin(), set.test.end());
  write(dir / "learn" / "y.i32", y);
  write(dir / "learn" / "test.u8", test);

  const analysis::Network::Matrix quat = hemispherised(joints);
  {
    const Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> rows = quat;
    write(dir / "learn" / "quat.f32", std::vector<float>(rows.data(), rows.data() + rows.size()));
  }
  std::cout << nlohmann::json{{"rows", n},
                              {"forest", forest_bench(set, x, analysis::Splits::binned)},
                              {"forest_exact", forest_bench(set, x, analysis::Splits::exact)},
                              {"autoencoder", autoencoder_bench(quat)},
                              {"sensor_net", sensor_net_bench(set)}}
                   .dump()
            << '\n';
}
