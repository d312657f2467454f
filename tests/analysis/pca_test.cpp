// PCA on exponential maps (SPEC §5) against scikit-learn: the decomposition on the reference
// matrices of pca.json, and the whole step on pipeline_small's per-participant oracle.
#include <gtest/gtest.h>
#include <handlab/analysis/pca.h>

#include <sstream>

#include "test_data.h"

namespace handlab::analysis {
namespace {

RowMatrix matrix(const nlohmann::json& rows) {
  RowMatrix m(static_cast<Eigen::Index>(rows.size()), static_cast<Eigen::Index>(rows.at(0).size()));
  for (Eigen::Index r = 0; r < m.rows(); ++r)
    for (Eigen::Index c = 0; c < m.cols(); ++c)
      m(r, c) = rows.at(static_cast<std::size_t>(r)).at(static_cast<std::size_t>(c)).get<double>();
  return m;
}

TEST(Pca, MatchesScikitLearnOnTheReferenceMatrices) {
  const auto vectors = test::load_json("vectors/pca.json");
  const double tol = vectors.at("tolerance").at("abs");
  const double ev_tol = vectors.at("tolerance").at("rank_deficient_ev_abs");
  for (const auto& c : vectors.at("cases")) {
    SCOPED_TRACE(c.at("name").get<std::string>());
    const Pca p = fit_pca(matrix(c.at("X")));
    const auto rank = c.at("rank").get<Eigen::Index>();
    EXPECT_LE((p.mean - test::vector(c.at("mean"))).cwiseAbs().maxCoeff(), tol);
    const Eigen::VectorXd ev = test::vector(c.at("explained_variance"));
    for (Eigen::Index i = 0; i < ev.size(); ++i)
      EXPECT_NEAR(p.explained_variance[i], ev[i], i < rank ? tol : ev_tol) << "component " << i;
    const Eigen::VectorXd evr = test::vector(c.at("explained_variance_ratio"));
    for (Eigen::Index i = 0; i < evr.size(); ++i)
      EXPECT_NEAR(p.explained_variance_ratio[i], evr[i], i < rank ? tol : ev_tol);
    const RowMatrix components = matrix(c.at("components"));
    ASSERT_EQ(components.rows(), rank);
    EXPECT_LE((p.components.topRows(rank) - components).cwiseAbs().maxCoeff(), tol);
  }
}

TEST(Pca, ReconstructionWithEveryComponentIsExact) {
  const auto vectors = test::load_json("vectors/pca.json");
  const RowMatrix x = matrix(vectors.at("cases").at(0).at("X"));
  const Pca p = fit_pca(x);
  EXPECT_LE((reconstruct(p, x, x.cols()) - x).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_THROW(fit_pca(x.topRows(1)), std::invalid_argument);
}

// Participant code of each row of recording.wide.csv, the oracle's row order.
std::vector<std::string> row_participants() {
  std::istringstream in(
      test::read_file(test::data_path("vectors/pipeline_small/recording.wide.csv")));
  std::string line;
  std::getline(in, line);
  std::vector<std::string> out;
  while (std::getline(in, line)) out.push_back(line.substr(0, line.find(',')));
  return out;
}

TEST(Pca, ExpmapPcaPerParticipantMatchesTheOracle) {
  const auto oracle = test::load_json("vectors/pipeline_small/oracle_steps.json");
  const auto& filtered = oracle.at("steps").at("quat_filtered");
  const auto participants = row_participants();
  ASSERT_EQ(participants.size(), filtered.size());
  std::vector<std::string> codes;
  for (const auto& c : participants)
    if (std::find(codes.begin(), codes.end(), c) == codes.end()) codes.push_back(c);
  ASSERT_EQ(codes.size(), oracle.at("pca_per_participant").size());
  for (std::size_t p = 0; p < codes.size(); ++p) {
    SCOPED_TRACE(codes[p]);
    const auto& want = oracle.at("pca_per_participant").at(std::to_string(p));
    std::vector<std::size_t> rows;
    for (std::size_t r = 0; r < participants.size(); ++r)
      if (participants[r] == codes[p]) rows.push_back(r);
    Quats joints(static_cast<Eigen::Index>(rows.size()) * kJoints, 4);
    for (std::size_t i = 0; i < rows.size(); ++i)
      for (int j = 0; j < kJoints; ++j)
        joints.row(static_cast<Eigen::Index>(i) * kJoints + j) =
            test::quat(filtered.at(rows[i]).at(static_cast<std::size_t>(j))).transpose();

    const ExpmapFeatures f = expmap_features(joints);
    for (int j = 0; j < kJoints; ++j)
      EXPECT_LE((f.mu[static_cast<std::size_t>(j)] -
                 test::quat(want.at("markley_mean").at(static_cast<std::size_t>(j))))
                    .cwiseAbs()
                    .maxCoeff(),
                1e-9);
    EXPECT_EQ(f.hemisphere_flips, want.at("hemisphere_flips").get<long>());
    EXPECT_LE((f.x - matrix(want.at("pca_input"))).cwiseAbs().maxCoeff(), 1e-9);

    const Pca pca = fit_pca(f.x);
    const auto& ref = want.at("pca");
    EXPECT_LE((pca.explained_variance_ratio - test::vector(ref.at("explained_variance_ratio")))
                  .cwiseAbs()
                  .maxCoeff(),
              1e-6);
    const auto fused = reconstruction_rmse_deg(joints, f, pca, 6);
    ASSERT_EQ(fused.size(), ref.at("reconstruction").size());
    for (const auto& rec : ref.at("reconstruction")) {
      const auto k = rec.at("k").get<Eigen::Index>();
      std::array<double, kJoints> per_joint{};
      const double rmse =
          angle_rmse_deg(joints, joints_from_features(f.mu, reconstruct(pca, f.x, k)), &per_joint);
      EXPECT_NEAR(rmse, rec.at("rmse_deg").get<double>(), 1e-6) << "k = " << k;
      EXPECT_NEAR(fused[static_cast<std::size_t>(k - 1)], rec.at("rmse_deg").get<double>(), 1e-6);
      for (int j = 0; j < kJoints; ++j)
        EXPECT_NEAR(per_joint[static_cast<std::size_t>(j)],
                    rec.at("per_joint_rmse_deg").at(static_cast<std::size_t>(j)).get<double>(),
                    1e-6);
    }
    // With all 45 components the reconstruction is the data.
    EXPECT_LT(angle_rmse_deg(joints, joints_from_features(f.mu, reconstruct(pca, f.x, 45))), 1e-6);
    // An eigenposture at c = 0 is the mean posture; at ±2σ it moves along its component.
    const auto zero = eigenposture(f, pca, 0, 0.0);
    EXPECT_LE((zero[3] - f.mu[3]).cwiseAbs().maxCoeff(), 1e-15);
    const auto plus = eigenposture(f, pca, 0, 2.0), minus = eigenposture(f, pca, 0, -2.0);
    Quats a(kJoints, 4), b(kJoints, 4), m(kJoints, 4);
    for (int j = 0; j < kJoints; ++j) {
      a.row(j) = plus[static_cast<std::size_t>(j)].transpose();
      b.row(j) = minus[static_cast<std::size_t>(j)].transpose();
      m.row(j) = f.mu[static_cast<std::size_t>(j)].transpose();
    }
    EXPECT_NEAR(angle_rmse_deg(a, m), angle_rmse_deg(b, m), 1e-9);  // symmetric about the mean
    EXPECT_GT(angle_rmse_deg(a, m), 0.0);
  }
}

}  // namespace
}  // namespace handlab::analysis
