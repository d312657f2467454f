// pipeline_small (tests/data/vectors/pipeline_small): every intermediate array of the reference
// pipeline, checked step by step from the relative quaternions on. Reading the CSV itself and
// the raw → relative step are tested with the CSV reader (tests/api).
#include <gtest/gtest.h>
#include <handlab/analysis/average.h>
#include <handlab/analysis/kinematics.h>
#include <handlab/analysis/rotation.h>

#include <sstream>

#include "test_data.h"

namespace handlab::analysis {
namespace {

constexpr double kTol = 1e-9;  // SPEC §9 (oracle arrays are printed with 12 decimals)

// Rows × 15 joints × D → (rows·15) × D, frame-major like our arrays.
template <int D>
Eigen::Matrix<double, Eigen::Dynamic, D, Eigen::RowMajor> steps(const nlohmann::json& a) {
  Eigen::Matrix<double, Eigen::Dynamic, D, Eigen::RowMajor> m(a.size() * kJoints, D);
  Eigen::Index r = 0;
  for (const auto& frame : a)
    for (const auto& joint : frame) {
      for (int d = 0; d < D; ++d) m(r, d) = joint.at(static_cast<std::size_t>(d)).get<double>();
      ++r;
    }
  return m;
}

// Trial boundaries of recording.wide.csv (frame 0 starts a trial), the oracle's row order.
std::vector<Eigen::Index> trial_starts() {
  std::istringstream in(
      test::read_file(test::data_path("vectors/pipeline_small/recording.wide.csv")));
  std::string line;
  std::getline(in, line);
  std::vector<Eigen::Index> starts;
  Eigen::Index row = 0;
  while (std::getline(in, line)) {
    std::istringstream fields(line);
    std::string field;
    for (int i = 0; i < 4; ++i) std::getline(fields, field, ',');
    if (field == "0") starts.push_back(row);
    ++row;
  }
  starts.push_back(row);
  return starts;
}

class PipelineSmall : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    oracle_ = new nlohmann::json(test::load_json("vectors/pipeline_small/oracle_steps.json"));
  }
  static void TearDownTestSuite() { delete oracle_; }
  static const nlohmann::json& step(const char* name) { return oracle_->at("steps").at(name); }
  static nlohmann::json* oracle_;
};
nlohmann::json* PipelineSmall::oracle_ = nullptr;

TEST_F(PipelineSmall, MarkleyMeansAndHemispherisationPerJoint) {
  const Quats rel = steps<4>(step("rel_quat"));
  const Quats hemi = steps<4>(step("rel_hemispherized"));
  const auto frames = static_cast<Eigen::Index>(step("rel_quat").size());
  for (int j = 0; j < kJoints; ++j) {
    Quats column(frames, 4);
    for (Eigen::Index f = 0; f < frames; ++f) column.row(f) = rel.row(f * kJoints + j);
    const auto mean = markley_mean(column);
    ASSERT_TRUE(mean.has_value());
    EXPECT_LE((*mean - test::quat(step("rel_markley_mean").at(j))).cwiseAbs().maxCoeff(), kTol);
    hemispherize(column, *mean);
    for (Eigen::Index f = 0; f < frames; ++f)
      EXPECT_LE((column.row(f) - hemi.row(f * kJoints + j)).cwiseAbs().maxCoeff(), kTol);
  }
}

TEST_F(PipelineSmall, ExpMapsFilteredPerTrialThenEuler) {
  const Quats rel = steps<4>(step("rel_hemispherized"));
  const Vec3s want_v = steps<3>(step("expmap"));
  const Vec3s want_vf = steps<3>(step("expmap_filtered"));
  const Quats want_qf = steps<4>(step("quat_filtered"));
  const Vec3s want_euler = steps<3>(step("euler_xzy_deg"));
  const auto& filter = oracle_->at("filter");
  const Iir f =
      butterworth_lowpass(filter.at("order").get<int>(), filter.at("cutoff_hz").get<double>(),
                          oracle_->at("data").at("fs").get<double>());

  Vec3s v;
  log(rel, v);
  EXPECT_LE((v - want_v).cwiseAbs().maxCoeff(), kTol);

  const auto starts = trial_starts();
  ASSERT_EQ(starts.size(), oracle_->at("data").at("trials").get<std::size_t>() + 1);
  for (std::size_t t = 0; t + 1 < starts.size(); ++t) {
    const Eigen::Index r0 = starts[t] * kJoints, n = (starts[t + 1] - starts[t]) * kJoints;
    Quats trial = rel.middleRows(r0, n);
    filter_joint_quaternions(f, trial);
    Vec3s vf, euler;
    log(trial, vf);
    EXPECT_LE((vf - want_vf.middleRows(r0, n)).cwiseAbs().maxCoeff(), kTol) << "trial " << t;
    EXPECT_LE((trial - want_qf.middleRows(r0, n)).cwiseAbs().maxCoeff(), kTol) << "trial " << t;
    euler_xzy(trial, euler);
    euler *= 180.0 / std::numbers::pi;
    EXPECT_LE((euler - want_euler.middleRows(r0, n)).cwiseAbs().maxCoeff(),
              kTol * 180.0 / std::numbers::pi)
        << "trial " << t;
  }
}

}  // namespace
}  // namespace handlab::analysis
