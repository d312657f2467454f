#include <gtest/gtest.h>
#include <handlab/analysis/filter.h>

#include "test_data.h"

namespace handlab::analysis {
namespace {

TEST(Butterworth, ReferenceCoefficientsAndInitialStates) {
  const auto doc = test::load_json("vectors/butter.json");
  const double tol = doc.at("tolerance").get<double>();
  ASSERT_FALSE(doc.at("cases").empty());
  for (const auto& c : doc.at("cases")) {
    SCOPED_TRACE(c.dump());
    const Iir f = butterworth_lowpass(c.at("order").get<int>(), c.at("cutoff_hz").get<double>(),
                                      c.at("fs_hz").get<double>());
    const Eigen::VectorXd b = test::vector(c.at("b")), a = test::vector(c.at("a"));
    ASSERT_EQ(f.b.size(), b.size());
    ASSERT_EQ(f.a.size(), a.size());
    EXPECT_LE((f.b - b).cwiseAbs().maxCoeff(), tol);
    EXPECT_LE((f.a - a).cwiseAbs().maxCoeff(), tol);
    const Eigen::VectorXd zi = lfilter_zi(f), want = test::vector(c.at("zi"));
    ASSERT_EQ(zi.size(), want.size());
    EXPECT_LE((zi - want).cwiseAbs().maxCoeff(), tol);
  }
}

TEST(Butterworth, RejectsCutoffsOutsideTheNyquistBand) {
  EXPECT_THROW(butterworth_lowpass(2, 0.0, 100.0), std::invalid_argument);
  EXPECT_THROW(butterworth_lowpass(2, 50.0, 100.0), std::invalid_argument);
  EXPECT_THROW(butterworth_lowpass(2, 5.0, 0.0), std::invalid_argument);
  EXPECT_THROW(butterworth_lowpass(0, 5.0, 100.0), std::invalid_argument);
}

Iir iir_of(const nlohmann::json& c) { return {test::vector(c.at("b")), test::vector(c.at("a"))}; }

TEST(Filtfilt, ReferenceOutputs) {
  const auto doc = test::load_json("vectors/filtfilt.json");
  const double tol = doc.at("tolerance").at("abs").get<double>();
  ASSERT_FALSE(doc.at("cases").empty());
  for (const auto& c : doc.at("cases")) {
    SCOPED_TRACE(c.at("name").get<std::string>());
    const Iir f = iir_of(c);
    if (c.at("x").at(0).is_array()) {  // a matrix, filtered per column (axis 0)
      const auto& rows = c.at("x");
      RowMatrix x(rows.size(), rows.at(0).size()), want(x.rows(), x.cols());
      for (Eigen::Index i = 0; i < x.rows(); ++i) {
        x.row(i) = test::vector(rows.at(static_cast<std::size_t>(i))).transpose();
        want.row(i) = test::vector(c.at("y").at(static_cast<std::size_t>(i))).transpose();
      }
      filtfilt(f, x);
      EXPECT_LE((x - want).cwiseAbs().maxCoeff(), tol);
    } else {
      Eigen::VectorXd x = test::vector(c.at("x"));
      filtfilt(f, x);
      const Eigen::VectorXd want = test::vector(c.at("y"));
      EXPECT_LE((x - want).cwiseAbs().maxCoeff(), tol * std::max(1.0, want.cwiseAbs().maxCoeff()));
    }
  }
}

TEST(Filtfilt, SignalsNoLongerThanPadlenAreRejected) {
  const auto doc = test::load_json("vectors/filtfilt.json");
  ASSERT_FALSE(doc.at("errors").empty());
  for (const auto& c : doc.at("errors")) {
    SCOPED_TRACE(c.at("name").get<std::string>());
    Eigen::VectorXd x = test::vector(c.at("x"));
    const Eigen::VectorXd before = x;
    EXPECT_THROW(filtfilt(iir_of(c), x), std::invalid_argument);
    EXPECT_EQ(x, before);  // nothing half-filtered
  }
}

TEST(Filtfilt, ConstantSignalIsUnchanged) {
  for (int order : {1, 2, 3, 4}) {
    const Iir f = butterworth_lowpass(order, 5.0, 100.0);
    RowMatrix x = RowMatrix::Constant(f.padlen() + 1, 3, -2.75);
    x.col(1).setConstant(0.125);
    const RowMatrix before = x;
    filtfilt(f, x);
    EXPECT_LE((x - before).cwiseAbs().maxCoeff(), 1e-12) << "order " << order;
  }
}

TEST(Filtfilt, ColumnsAreFilteredIndependently) {
  const Iir f = butterworth_lowpass(2, 5.0, 100.0);
  RowMatrix x(50, 3);
  for (Eigen::Index i = 0; i < x.rows(); ++i)
    x.row(i) << std::sin(0.3 * i), std::cos(1.7 * i), 0.01 * i * i;
  RowMatrix together = x;
  filtfilt(f, together);
  for (Eigen::Index j = 0; j < x.cols(); ++j) {
    Eigen::VectorXd col = x.col(j);
    filtfilt(f, col);
    EXPECT_EQ((together.col(j) - col).cwiseAbs().maxCoeff(), 0.0) << "column " << j;
  }
}

TEST(CausalFilter, EqualsScipysLfilterRunOnceAndTwiceAndItsGroupDelay) {
  const auto doc = test::load_json("filter/causal.json");
  ASSERT_EQ(doc.at("cases").size(), 3u);
  for (const auto& c : doc.at("cases")) {
    SCOPED_TRACE(c.dump().substr(0, 40));
    const Iir f = butterworth_lowpass(2, c.at("cutoff_hz").get<double>(), c.at("fs").get<double>());
    EXPECT_NEAR(dc_group_delay_samples(f), c.at("dc_group_delay_samples").get<double>(), 1e-9);
    const Eigen::VectorXd x = test::vector(c.at("x"));
    for (const auto& [passes, name] : {std::pair{1, "once"}, std::pair{2, "twice"}}) {
      const Eigen::VectorXd want = test::vector(c.at(name));
      CausalFilter causal(f, 2, passes);  // two columns: the signal and its negative
      EXPECT_DOUBLE_EQ(causal.delay_samples(), passes * dc_group_delay_samples(f));
      double worst = 0.0;
      for (Eigen::Index i = 0; i < x.size(); ++i) {
        Eigen::RowVectorXd sample(2);
        sample << x[i], -x[i];
        causal.step(sample);
        worst = std::max({worst, std::abs(sample[0] - want[i]), std::abs(sample[1] + want[i])});
      }
      EXPECT_LE(worst, 1e-12) << name;
    }
  }
}

TEST(CausalFilter, ARampLagsByTheGroupDelayAndAConstantPassesFromTheFirstSample) {
  const Iir f = butterworth_lowpass(2, 5.0, 100.0);
  CausalFilter causal(f, 1, 2);
  Eigen::RowVectorXd v(1);
  for (int i = 0; i < 50; ++i) {
    v[0] = 3.0;
    causal.step(v);
    EXPECT_NEAR(v[0], 3.0, 1e-12) << i;
  }
  causal.reset();  // a ramp of slope 1 per sample, once settled, is the input delay_samples ago
  for (int i = 0; i < 2000; ++i) {
    v[0] = i;
    causal.step(v);
    if (i > 1000) {
      EXPECT_NEAR(static_cast<double>(i) - v[0], causal.delay_samples(), 1e-6) << i;
    }
  }
  Eigen::RowVectorXd two(2);
  EXPECT_THROW(causal.step(two), std::invalid_argument);
  EXPECT_THROW(CausalFilter(f, 1, 0), std::invalid_argument);
}

}  // namespace
}  // namespace handlab::analysis
