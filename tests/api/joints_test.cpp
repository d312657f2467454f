// The joints use case end to end on pipeline_small: raw CSV → joint CSV, compared with the
// reference pipeline's arrays (oracle_steps.json) to SPEC §9 tolerances.
#include <gtest/gtest.h>
#include <handlab/analysis/rotation.h>
#include <handlab/api/errors.h>
#include <handlab/api/io/csv.h>
#include <handlab/api/joints.h>

#include <fstream>
#include <sstream>

#include "test_data.h"

namespace handlab::api {
namespace {

using analysis::kJoints;

struct JointRows {
  std::vector<std::string> header;
  std::vector<std::vector<std::string>> rows;
};

JointRows parse_output(const std::string& text) {
  std::istringstream in(text);
  io::LineReader lines(in);
  std::string_view line;
  std::vector<std::string_view> f;
  JointRows out;
  lines.next(line);
  io::split(line, f);
  out.header.assign(f.begin(), f.end());
  while (lines.next(line)) {
    io::split(line, f);
    out.rows.emplace_back(f.begin(), f.end());
  }
  return out;
}

double num(const std::string& s) { return *io::parse_double(s); }

class JointsPipelineSmall : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    oracle_ = new nlohmann::json(test::load_json("vectors/pipeline_small/oracle_steps.json"));
    std::ifstream in(test::data_path("vectors/pipeline_small/recording.long.csv"),
                     std::ios::binary);
    recording_ = new io::Recording(io::read_recording_csv(in, "recording.long.csv"));
  }
  static void TearDownTestSuite() {
    delete oracle_;
    delete recording_;
  }
  static JointRows run(const JointsOptions& options) {
    std::ostringstream out;
    write_joints_csv(*recording_, analysis::identity_boresight(), options, "recording.long.csv",
                     out);
    return parse_output(out.str());
  }
  // Oracle step `name`, frame-major rows × 15 joints × components.
  static const nlohmann::json& at(const char* name, std::size_t row) {
    return oracle_->at("steps").at(name).at(row / kJoints).at(row % kJoints);
  }
  static nlohmann::json* oracle_;
  static io::Recording* recording_;
};
nlohmann::json* JointsPipelineSmall::oracle_ = nullptr;
io::Recording* JointsPipelineSmall::recording_ = nullptr;

constexpr double kTol = 1e-9;  // SPEC §9

TEST_F(JointsPipelineSmall, UnfilteredJointsAreTheRelativeQuaternions) {
  const JointRows out = run({});
  EXPECT_EQ(out.header.size(), 16u);
  ASSERT_EQ(out.rows.size(), 160u * kJoints);
  for (std::size_t r = 0; r < out.rows.size(); ++r) {
    const auto& row = out.rows[r];
    EXPECT_EQ(row[5], analysis::kJointTable[r % kJoints].name);
    EXPECT_EQ(std::stoul(row[3]), (r / kJoints) % 40);
    const analysis::Quat want = analysis::canonical(test::quat(at("rel_quat", r)));
    for (int k = 0; k < 4; ++k) ASSERT_NEAR(num(row[6 + k]), want[k], kTol) << "row " << r;
    const analysis::Vec3 v = test::vec3(at("expmap", r));
    for (int k = 0; k < 3; ++k) ASSERT_NEAR(num(row[10 + k]), v[k], kTol) << "row " << r;
  }
}

TEST_F(JointsPipelineSmall, FilteredJointsAndEulerAnglesMatchTheReference) {
  JointsOptions options;
  options.filter_hz = oracle_->at("filter").at("cutoff_hz").get<double>();
  options.rate_hz = oracle_->at("data").at("fs").get<double>();
  const JointRows out = run(options);
  ASSERT_EQ(out.rows.size(), 160u * kJoints);
  const double deg_tol = kTol * 180.0 / std::numbers::pi;
  for (std::size_t r = 0; r < out.rows.size(); ++r) {
    const auto& row = out.rows[r];
    const analysis::Quat q = test::quat(at("quat_filtered", r));
    for (int k = 0; k < 4; ++k) ASSERT_NEAR(num(row[6 + k]), q[k], kTol) << "row " << r;
    const analysis::Vec3 v = test::vec3(at("expmap_filtered", r));
    for (int k = 0; k < 3; ++k) ASSERT_NEAR(num(row[10 + k]), v[k], kTol) << "row " << r;
    const analysis::Vec3 e = test::vec3(at("euler_xzy_deg", r));
    for (int k = 0; k < 3; ++k) ASSERT_NEAR(num(row[13 + k]), e[k], deg_tol) << "row " << r;
  }
}

TEST_F(JointsPipelineSmall, BoresightMakesItsPoseTheZeroPosture) {
  // Boresight on frame 0 of the first trial: that frame's joints become the identity.
  analysis::Boresight b;
  for (int s = 0; s < analysis::kStations; ++s)
    b[s] = recording_->trials[0].raw.row(s).transpose().normalized();
  std::ostringstream out;
  write_joints_csv(*recording_, b, {}, "recording.long.csv", out);
  const JointRows rows = parse_output(out.str());
  for (int j = 0; j < kJoints; ++j) {
    EXPECT_NEAR(num(rows.rows[j][6]), 1.0, 1e-10);
    for (int k = 13; k < 16; ++k) EXPECT_NEAR(num(rows.rows[j][k]), 0.0, 1e-8);
  }
}

TEST_F(JointsPipelineSmall, TooShortTrialIsAnErrorBeforeAnyOutput) {
  io::Recording short_one = *recording_;
  short_one.trials[2].t.resize(9);
  short_one.trials[2].raw.conservativeResize(9 * analysis::kStations, 4);
  JointsOptions options;
  options.filter_hz = 5.0;
  std::ostringstream out;
  try {
    write_joints_csv(short_one, analysis::identity_boresight(), options, "x.csv", out);
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_EQ(e.line(), short_one.trials[2].first_line);
    EXPECT_NE(e.message().find("has 9 frames"), std::string::npos) << e.what();
  }
  EXPECT_TRUE(out.str().empty());
}

TEST_F(JointsPipelineSmall, BadFilterSettingsAreInputErrors) {
  JointsOptions options;
  options.filter_hz = 60.0;  // above Nyquist at 100 Hz
  std::ostringstream out;
  EXPECT_THROW(write_joints_csv(*recording_, analysis::identity_boresight(), options, "x", out),
               InputError);
  options.filter_hz = 5.0;
  options.rate_hz = -1.0;
  EXPECT_THROW(write_joints_csv(*recording_, analysis::identity_boresight(), options, "x", out),
               InputError);
  EXPECT_TRUE(out.str().empty());
}

TEST_F(JointsPipelineSmall, MismatchedRateIsWarnedAbout) {
  JointsOptions options;
  options.filter_hz = 5.0;
  options.rate_hz = 120.0;
  std::ostringstream out;
  const auto summary =
      write_joints_csv(*recording_, analysis::identity_boresight(), options, "x", out);
  ASSERT_FALSE(summary.warnings.empty());
  EXPECT_NE(summary.warnings[0].find("timestamps imply 100"), std::string::npos);
}

}  // namespace
}  // namespace handlab::api

namespace handlab::api {
namespace {

TEST_F(JointsPipelineSmall, DeviceFrameIsReexpressedInTheSourceFrame) {
  JointsOptions options;
  options.device_to_source = analysis::Quat(0.0, 1.0, 0.0, 0.0);  // Polhemus +Z down: 180° about X
  std::ostringstream plain, turned;
  write_joints_csv(*recording_, analysis::identity_boresight(), {}, "x", plain);
  write_joints_csv(*recording_, analysis::identity_boresight(), options, "x", turned);
  const JointRows a = parse_output(plain.str()), b = parse_output(turned.str());
  ASSERT_EQ(a.rows.size(), b.rows.size());
  for (std::size_t r = 0; r < a.rows.size(); r += 97) {
    const analysis::Quat q(num(a.rows[r][6]), num(a.rows[r][7]), num(a.rows[r][8]),
                           num(a.rows[r][9]));
    const analysis::Quat want =
        analysis::canonical(analysis::reexpress(options.device_to_source, q));
    for (int k = 0; k < 4; ++k) EXPECT_NEAR(num(b.rows[r][6 + k]), want[k], 1e-9) << "row " << r;
  }
}

}  // namespace
}  // namespace handlab::api
