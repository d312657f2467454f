// Reduced-sensor prediction: the input joints are the measured ones, the others are the network's
// exp(ŷ) of their logs, and stations outside the layout do not matter.
#include <gtest/gtest.h>
#include <handlab/analysis/rotation.h>
#include <handlab/analysis/simulator.h>
#include <handlab/api/joints.h>
#include <handlab/api/reduced.h>

namespace handlab::api {
namespace {

TEST(ReducedSensors, InputsAreMeasuredOutputsPredictedAndOtherStationsIgnored) {
  ReducedSensorModel m;
  m.inputs = {2, 3};  // T_IP (stations 3, 4) and I_MCP (1, 5)
  for (int j = 0; j < analysis::kJoints; ++j)
    if (j != 2 && j != 3) m.outputs.push_back(j);
  m.stations = {1, 3, 4, 5};
  m.net = analysis::BasicNetwork<double>(
      6, {{4, analysis::Activation::tanh}, {39, analysis::Activation::linear}}, 1);
  const analysis::SimulatorSettings settings;
  const auto who = analysis::simulated_participant(2, settings);
  analysis::Quats raw(3 * 16, 4);
  for (int f = 0; f < 3; ++f) {
    const auto frame =
        analysis::sensor_frame(analysis::default_target(4), who, settings, f * 0.01, 9, f);
    for (int s = 0; s < 16; ++s)
      raw.row(f * 16 + s) = frame[static_cast<std::size_t>(s)].transpose();
  }
  const analysis::Boresight b = analysis::identity_boresight();
  const analysis::Quats all = predict_joints(m, raw, b);
  analysis::Quats partial_raw = raw;
  for (int f = 0; f < 3; ++f)
    for (int s = 1; s <= 16; ++s)
      if (std::find(m.stations.begin(), m.stations.end(), s) == m.stations.end())
        partial_raw.row(f * 16 + s - 1).setConstant(std::nan(""));
  EXPECT_EQ(predict_joints(m, partial_raw, b), all);

  io::TrialSamples samples;
  samples.t = {0, 0.01, 0.02};
  samples.raw = raw;
  const analysis::Quats measured = trial_joints(samples, b, std::nullopt).q;
  for (int f = 0; f < 3; ++f) {
    Eigen::MatrixXd in(1, 6);
    for (int i = 0; i < 2; ++i)
      in.block<1, 3>(0, 3 * i) =
          analysis::log(
              analysis::Quat(
                  measured.row(f * 15 + m.inputs[static_cast<std::size_t>(i)]).transpose()))
              .transpose();
    const Eigen::MatrixXd out = m.net.predict(in);
    for (int i : m.inputs) EXPECT_EQ(all.row(f * 15 + i), measured.row(f * 15 + i));
    for (std::size_t o = 0; o < m.outputs.size(); ++o) {
      const analysis::Quat expected =
          analysis::exp(out.block<1, 3>(0, 3 * static_cast<Eigen::Index>(o)).transpose());
      EXPECT_LT((all.row(f * 15 + m.outputs[o]).transpose() - expected).norm(), 1e-12);
    }
  }
  partial_raw.row(16 + 4).setConstant(std::nan(""));  // station 5 of frame 1: the layout's
  const analysis::Quats missing = predict_joints(m, partial_raw, b);
  EXPECT_FALSE(missing.middleRows(15, 15).allFinite());
  EXPECT_TRUE(missing.middleRows(0, 15).allFinite());
}

}  // namespace
}  // namespace handlab::api
