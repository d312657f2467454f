#include <gtest/gtest.h>
#include <handlab/analysis/average.h>
#include <handlab/analysis/random.h>
#include <handlab/analysis/rotation.h>

#include "test_data.h"

namespace handlab::analysis {
namespace {

TEST(Markley, ReferenceVectors) {
  const auto doc = test::load_json("vectors/markley_mean.json");
  const double tol = doc.at("tolerance").get<double>();
  int ill_posed = 0;
  ASSERT_FALSE(doc.at("cases").empty());
  for (const auto& c : doc.at("cases")) {
    SCOPED_TRACE(c.at("name").get<std::string>());
    Quats q = test::quats(c.at("quats"));
    const auto mean = markley_mean(q);
    if (!c.at("well_posed").get<bool>()) {
      EXPECT_FALSE(mean.has_value());
      ++ill_posed;
      continue;
    }
    ASSERT_TRUE(mean.has_value());
    EXPECT_LE((*mean - test::quat(c.at("mean"))).cwiseAbs().maxCoeff(), tol);  // sign fixed
    const Quats want = test::quats(c.at("hemispherized"));
    const long flips = hemispherize(q, *mean);
    EXPECT_LE((q - want).cwiseAbs().maxCoeff(), tol);
    long expected_flips = 0;
    const Quats in = test::quats(c.at("quats"));
    for (Eigen::Index i = 0; i < in.rows(); ++i) expected_flips += (in.row(i) != want.row(i));
    EXPECT_EQ(flips, expected_flips);
  }
  EXPECT_GT(ill_posed, 0);
}

TEST(Markley, MeanOfARepeatedRotationIsThatRotationWhateverTheSigns) {
  const Quat r = exp(Vec3(-0.4, 1.1, 0.25));
  Quats q(7, 4);
  for (Eigen::Index i = 0; i < q.rows(); ++i) q.row(i) = (i % 3 ? r : Quat(-r)).transpose();
  const auto mean = markley_mean(q);
  ASSERT_TRUE(mean.has_value());
  EXPECT_LE((*mean - canonical(r)).cwiseAbs().maxCoeff(), 1e-14);
}

TEST(Markley, WeightedEqualsPlainForEqualWeightsAndIgnoresZeroWeights) {
  Random rng(5);
  const auto n = [](Random& r) { return 0.2 * r.normal(); };
  Quats q(20, 4);
  for (Eigen::Index i = 0; i < q.rows(); ++i)
    q.row(i) = exp(Vec3(0.3 + n(rng), n(rng), -0.2 + n(rng))).transpose();
  const std::vector<double> equal(20, 2.5);
  EXPECT_LE((*markley_mean(q, equal) - *markley_mean(q)).cwiseAbs().maxCoeff(), 1e-14);

  std::vector<double> first_ten(20, 0.0);
  std::fill(first_ten.begin(), first_ten.begin() + 10, 1.0);
  const Quats top = q.topRows(10);
  EXPECT_LE((*markley_mean(q, first_ten) - *markley_mean(top)).cwiseAbs().maxCoeff(), 1e-14);

  EXPECT_FALSE(markley_mean(q, std::vector<double>(20, 0.0)).has_value());
  EXPECT_THROW(markley_mean(q, std::vector<double>(3, 1.0)), std::invalid_argument);
  std::vector<double> negative(20, 1.0);
  negative[4] = -1.0;
  EXPECT_THROW(markley_mean(q, negative), std::invalid_argument);
}

TEST(Markley, EmptyInputHasNoMean) { EXPECT_FALSE(markley_mean(Quats(0, 4)).has_value()); }

TEST(Hemispherize, ReferenceVectors) {
  const auto doc = test::load_json("vectors/hemispherize.json");
  ASSERT_FALSE(doc.at("cases").empty());
  for (const auto& c : doc.at("cases")) {
    Quats q = test::quats(c.at("quats"));
    const Quats want = test::quats(c.at("out"));
    long expected = 0;
    for (Eigen::Index i = 0; i < q.rows(); ++i) expected += (q.row(i) != want.row(i));
    EXPECT_EQ(hemispherize(q, test::quat(c.at("ref"))), expected);
    EXPECT_EQ(q, want);  // tolerance 0: a sign flip is exact
  }
}

}  // namespace
}  // namespace handlab::analysis

namespace handlab::analysis {
namespace {

TEST(MaxDeviation, IsTheLargestAngleFromTheMean) {
  Quats q(3, 4);
  q.row(0) = identity().transpose();
  q.row(1) = exp(Vec3(0.02, 0.0, 0.0)).transpose();
  q.row(2) = (-exp(Vec3(0.0, -0.05, 0.0))).transpose();  // sign does not matter
  EXPECT_NEAR(max_deviation(q, identity()), 0.05, 1e-15);
  EXPECT_EQ(max_deviation(Quats(0, 4), identity()), 0.0);
}

}  // namespace
}  // namespace handlab::analysis
