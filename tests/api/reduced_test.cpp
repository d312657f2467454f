// Reduced-sensor prediction: the input joints are the measured ones filtered as the model's
// training joints were, the others are the network's exp(ŷ) of their logs, and stations outside
// the layout do not matter. Live, the filter is causal and the hand lags by the delay it reports.
#include <gtest/gtest.h>
#include <handlab/analysis/rotation.h>
#include <handlab/analysis/simulator.h>
#include <handlab/api/joints.h>
#include <handlab/api/reduced.h>

#include <cmath>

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
  const analysis::Quats all = predict_joints(m, raw, 100.0, b);
  analysis::Quats partial_raw = raw;
  for (int f = 0; f < 3; ++f)
    for (int s = 1; s <= 16; ++s)
      if (std::find(m.stations.begin(), m.stations.end(), s) == m.stations.end())
        partial_raw.row(f * 16 + s - 1).setConstant(std::nan(""));
  EXPECT_EQ(predict_joints(m, partial_raw, 100.0, b), all);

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
    for (int i : m.inputs)
      EXPECT_LT((all.row(f * 15 + i) - measured.row(f * 15 + i)).norm(), 1e-12);
    for (std::size_t o = 0; o < m.outputs.size(); ++o) {
      const analysis::Quat expected =
          analysis::exp(out.block<1, 3>(0, 3 * static_cast<Eigen::Index>(o)).transpose());
      EXPECT_LT((all.row(f * 15 + m.outputs[o]).transpose() - expected).norm(), 1e-12);
    }
  }
  partial_raw.row(16 + 4).setConstant(std::nan(""));  // station 5 of frame 1: the layout's
  const analysis::Quats missing = predict_joints(m, partial_raw, 100.0, b);
  EXPECT_FALSE(missing.middleRows(15, 15).allFinite());
  EXPECT_TRUE(missing.middleRows(0, 15).allFinite());
}

// A model whose training joints were filtered at 5 Hz, and 4 s of a simulated trial at 100 Hz
// (the hand moves from rest to a posture in its first seconds).
struct FilteredModel : ::testing::Test {
  ReducedSensorModel m;
  io::TrialSamples samples;
  const analysis::Boresight b = analysis::identity_boresight();
  static constexpr int kFrames = 400;

  void SetUp() override {
    m.inputs = {3, 6};  // I_MCP (stations 1, 5) and M_MCP (1, 8)
    for (int j = 0; j < analysis::kJoints; ++j)
      if (j != 3 && j != 6) m.outputs.push_back(j);
    m.stations = {1, 5, 8};
    m.filter_hz = 5.0;
    m.net = analysis::BasicNetwork<double>(
        6, {{8, analysis::Activation::tanh}, {39, analysis::Activation::linear}}, 3);
    const analysis::SimulatorSettings settings;
    const auto who = analysis::simulated_participant(6, settings);
    samples.raw.resize(kFrames * 16, 4);
    for (int f = 0; f < kFrames; ++f) {
      samples.t.push_back(f * 0.01);
      const auto frame =
          analysis::sensor_frame(analysis::default_target(8), who, settings, f * 0.01, 5, f);
      for (int s = 0; s < 16; ++s)
        samples.raw.row(f * 16 + s) = frame[static_cast<std::size_t>(s)].transpose();
    }
  }
  // The exponential map of joint j at frame f.
  static Eigen::Vector3d map(const analysis::Quats& q, int f, int j) {
    return analysis::log(analysis::Quat(q.row(f * 15 + j).transpose()));
  }
};

TEST_F(FilteredModel, AStoredTrialsInputsAreFilteredAsTheTrainingJointsWere) {
  const analysis::Quats all = predict_joints(m, samples.raw, 100.0, b);
  // The training path (job_joints): every joint of the trial filtered (SPEC §4).
  const analysis::Quats trained =
      trial_joints(samples, b, analysis::butterworth_lowpass(2, 5.0, 100.0)).q;
  const analysis::Quats raw_joints = trial_joints(samples, b, std::nullopt).q;
  double moved = 0.0;
  for (int f = 0; f < kFrames; ++f) {
    Eigen::MatrixXd in(1, 6);
    for (int i = 0; i < 2; ++i) {
      const int j = m.inputs[static_cast<std::size_t>(i)];
      EXPECT_LT((map(all, f, j) - map(trained, f, j)).norm(), 1e-9) << f;
      moved = std::max(moved, (map(raw_joints, f, j) - map(trained, f, j)).norm());
      in.block<1, 3>(0, 3 * i) = map(trained, f, j).transpose();
    }
    const Eigen::MatrixXd out = m.net.predict(in);
    for (std::size_t o = 0; o < m.outputs.size(); ++o)
      EXPECT_LT((map(all, f, m.outputs[o]) -
                 out.block<1, 3>(0, 3 * static_cast<Eigen::Index>(o)).transpose())
                    .norm(),
                1e-9);
  }
  EXPECT_GT(moved, 1e-3);  // the filter did something: the noise it removed
  analysis::Quats short_trial = samples.raw.topRows(9 * 16);  // padlen 9: too short
  EXPECT_THROW(predict_joints(m, short_trial, 100.0, b), std::invalid_argument);
}

TEST_F(FilteredModel, LiveInputsAreFilteredCausallyAndLagByTheReportedDelay) {
  LivePredictor live(std::make_shared<const ReducedSensorModel>(m), 100.0);
  const analysis::Iir f5 = analysis::butterworth_lowpass(2, 5.0, 100.0);
  EXPECT_NEAR(live.delay_s(), 2 * analysis::dc_group_delay_samples(f5) / 100.0, 1e-12);
  EXPECT_NEAR(live.delay_s(), 0.0893, 0.001);  // 2 × 4.46 samples at 100 Hz (scipy)
  const analysis::Quats trained = trial_joints(samples, b, f5).q;
  const double lag = live.delay_s() * 100.0;  // in frames
  double delayed = 0.0, undelayed = 0.0;
  for (int f = 0; f < kFrames; ++f) {
    const auto q =
        live.frame(samples.raw.middleRows(f * 16, 16), samples.t[f], b, analysis::identity(), true);
    ASSERT_TRUE(q) << f;
    if (f < 50 || f >= kFrames - 20) continue;  // the ends of a filtfilt differ from any causal
    const int before = static_cast<int>(std::floor(f - lag));
    const double w = f - lag - before;
    for (const int j : m.inputs) {
      const Eigen::Vector3d then =
          (1 - w) * map(trained, before, j) + w * map(trained, before + 1, j);
      delayed = std::max(delayed, (map(*q, 0, j) - then).norm());
      undelayed = std::max(undelayed, (map(*q, 0, j) - map(trained, f, j)).norm());
    }
    Eigen::MatrixXd in(1, 6);
    for (int i = 0; i < 2; ++i)
      in.block<1, 3>(0, 3 * i) = map(*q, 0, m.inputs[static_cast<std::size_t>(i)]).transpose();
    const Eigen::MatrixXd out = m.net.predict(in);
    for (std::size_t o = 0; o < m.outputs.size(); ++o)
      EXPECT_LT((map(*q, 0, m.outputs[o]) -
                 out.block<1, 3>(0, 3 * static_cast<Eigen::Index>(o)).transpose())
                    .norm(),
                1e-9);
  }
  // Measured: 0.06° once delayed, 7.3° without (the hand moves towards its posture).
  EXPECT_LT(delayed, 0.2 * M_PI / 180);
  EXPECT_LT(delayed, 0.05 * undelayed);
}

// A restarted filter starts in the steady state of its first frame: that frame's inputs come
// out as measured.
TEST_F(FilteredModel, ALiveGapOrAFrameWithoutTheLayoutsStationsRestartsTheFilter) {
  LivePredictor live(std::make_shared<const ReducedSensorModel>(m), 100.0);
  const analysis::Quats measured = trial_joints(samples, b, std::nullopt).q;
  const auto at = [&](int f) { return analysis::Quats(samples.raw.middleRows(f * 16, 16)); };
  // The input joints of a live result against frame f's measured ones.
  const auto as_measured = [&](const std::optional<analysis::Quats>& q, int f) {
    double worst = 0;
    for (const int j : m.inputs)
      worst = std::max(worst, (map(*q, 0, j) - map(measured, f, j)).norm());
    return worst;
  };
  for (int f = 0; f < 100; ++f) live.frame(at(f), samples.t[f], b, analysis::identity(), false);
  EXPECT_GT(as_measured(live.frame(at(100), 1.00, b, analysis::identity(), true), 100), 1e-4);
  // 0.15 s without a frame: restarted.
  EXPECT_LT(as_measured(live.frame(at(115), 1.15, b, analysis::identity(), true), 115), 1e-12);
  EXPECT_GT(as_measured(live.frame(at(116), 1.16, b, analysis::identity(), true), 116), 1e-6);
  // A frame without station 5 (the layout's) is not predicted, and the next one starts over.
  analysis::Quats without = at(117);
  without.row(4).setConstant(std::nan(""));
  EXPECT_FALSE(live.frame(without, 1.17, b, analysis::identity(), true));
  EXPECT_LT(as_measured(live.frame(at(118), 1.18, b, analysis::identity(), true), 118), 1e-12);
  EXPECT_FALSE(live.frame(at(119), 1.19, b, analysis::identity(), false));  // filtered only
  live.reset();                                                             // e.g. a new boresight
  EXPECT_LT(as_measured(live.frame(at(120), 1.20, b, analysis::identity(), true), 120), 1e-12);
  analysis::Quats other = at(121);
  other.row(10).setConstant(std::nan(""));  // station 11 is not the layout's
  EXPECT_TRUE(live.frame(other, 1.21, b, analysis::identity(), true));
}

// A stored trial with a layout station missing in one frame: that frame is not predicted, and
// the frames around it are as if each side were a trial of its own.
TEST_F(FilteredModel, AStoredTrialsGapDoesNotBendTheFramesAroundIt) {
  analysis::Quats raw = samples.raw;
  raw.row(200 * 16 + 4).setConstant(std::nan(""));  // station 5 of frame 200
  const analysis::Quats all = predict_joints(m, raw, 100.0, b);
  EXPECT_FALSE(all.middleRows(200 * 15, 15).allFinite());
  const analysis::Quats before = predict_joints(m, raw.topRows(200 * 16), 100.0, b);
  const analysis::Quats after = predict_joints(m, raw.bottomRows(199 * 16), 100.0, b);
  EXPECT_LT((all.topRows(200 * 15) - before).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_LT((all.bottomRows(199 * 15) - after).cwiseAbs().maxCoeff(), 1e-12);
  raw.row(5 * 16 + 4).setConstant(std::nan(""));  // frames 0-4: too short to filter
  const analysis::Quats short_run = predict_joints(m, raw, 100.0, b);
  EXPECT_FALSE(short_run.topRows(5 * 15).array().isFinite().any());
  EXPECT_TRUE(short_run.middleRows(6 * 15, 15).allFinite());
}

}  // namespace
}  // namespace handlab::api
