// Every job type run without a server (issue 19): a small study stored through storage's
// functions (two participants, a protocol, sessions with both boresight stages, accepted trials
// and a rejected attempt), read back with job_input(db, sessions), each type run with run_job and
// its result held against what SPEC §5, §6 and §10 say of it. The expected numbers come from the
// postures the study was built from, by formulas written here (Eigen's AngleAxis rotations, the
// covariance of the flexion angles), never from HandLab's own output. The learning jobs, the report
// and the jobs' refusals are jobs_learning_test.cpp's.
#include "job_study.h"

namespace handlab::api::jobs_test {
namespace {

TEST_F(JobStudy, EveryJobTypeHasItsTests) {
  const std::vector<std::string> types = job_types();
  EXPECT_EQ(std::set<std::string>(types.begin(), types.end()), kTypesTested)
      << "a job type without its tests in tests/api/jobs_test.cpp (or a tested type gone)";
  for (const auto& t : types) EXPECT_FALSE(small_params(t).is_null()) << t;
}

TEST_F(JobStudy, TheInputIsTheAcceptedTrialsWithTheirSessionsBoresight) {
  const JobInput in = input();
  ASSERT_EQ(in.trials.size(), 22u);  // P01: 5 movements × 2, P02: 6 × 2; the rejected left out
  for (const JobTrial& t : in.trials) {
    EXPECT_EQ(t.samples.frames(), static_cast<std::size_t>(kFrames));
    EXPECT_DOUBLE_EQ(t.samples.t.front(), 0.0);  // trial time, from the tracker's clock
    EXPECT_DOUBLE_EQ(t.rate_hz, kRateHz);
    EXPECT_NE(t.trial_id, 0);
    const std::string m = t.samples.id.movement;
    EXPECT_EQ(t.kind, m[0] == 'A' ? "posture" : m[0] == 'G' ? "grasp" : "other") << m;
  }
  EXPECT_THROW(job_input(db, {sessions[1] + 100}), InputError);
}

// SPEC §1–2, §10: the 21 DoF of each frame are the angles the hand was set to, and `rom` their
// statistics over the inputs (numpy's linear quartiles, population sd).
TEST_F(JobStudy, JointAnglesAreThePosturesSetAndTheirRangeOfMotion) {
  const JobOutput out = run_checked("joint-angles", {{"filter_hz", nullptr}});
  const json& r = out.result;
  ASSERT_EQ(r.at("trials").size(), 22u);
  for (const std::string who : {"P01", "P02"}) {
    const json& rom = r.at("rom_by_participant").at(who);
    ASSERT_EQ(rom.size(), 21u);
    for (std::size_t d = 0; d < 21; ++d) {
      std::vector<double> v;
      for (const std::size_t m : movements_of(who))
        for (int rep = 1; rep <= 2; ++rep)
          for (int f = 0; f < kFrames; ++f) v.push_back(angles_at(who, m, rep, f)[d]);
      std::sort(v.begin(), v.end());
      double mean = 0, ss = 0;
      for (double x : v) mean += x;
      mean /= static_cast<double>(v.size());
      for (double x : v) ss += (x - mean) * (x - mean);
      const json& s = rom.at(kSpecDofs[d]);
      const double tol = 1e-9;  // degrees: rotations composed and decoded in double precision
      EXPECT_NEAR(s.at("min").get<double>(), v.front(), tol) << who << " " << kSpecDofs[d];
      EXPECT_NEAR(s.at("max").get<double>(), v.back(), tol) << who << " " << kSpecDofs[d];
      EXPECT_NEAR(s.at("median").get<double>(), quantile_of_sorted(v, 0.5), tol) << kSpecDofs[d];
      EXPECT_NEAR(s.at("q1").get<double>(), quantile_of_sorted(v, 0.25), tol) << kSpecDofs[d];
      EXPECT_NEAR(s.at("q3").get<double>(), quantile_of_sorted(v, 0.75), tol) << kSpecDofs[d];
      EXPECT_NEAR(s.at("mean").get<double>(), mean, tol) << kSpecDofs[d];
      EXPECT_NEAR(s.at("sd").get<double>(), std::sqrt(ss / static_cast<double>(v.size())), tol)
          << kSpecDofs[d];
    }
  }
  // Over the inputs: the extremes of both participants'.
  const json& rom = r.at("rom");
  ASSERT_EQ(rom.size(), 21u);
  for (std::size_t d = 0; d < 21; ++d) {
    const json& a = r.at("rom_by_participant").at("P01").at(kSpecDofs[d]);
    const json& b = r.at("rom_by_participant").at("P02").at(kSpecDofs[d]);
    EXPECT_DOUBLE_EQ(rom.at(kSpecDofs[d]).at("min").get<double>(),
                     std::min(a.at("min").get<double>(), b.at("min").get<double>()));
    EXPECT_DOUBLE_EQ(rom.at(kSpecDofs[d]).at("max").get<double>(),
                     std::max(a.at("max").get<double>(), b.at("max").get<double>()));
  }
  const std::set<std::string> figures = names_of(r.at("figures"));
  for (const char* f : {"timeseries_thumb", "timeseries_index", "timeseries_middle",
                        "timeseries_ring", "timeseries_little", "rom", "rom_pooled"})
    EXPECT_TRUE(figures.count(f)) << f;
  EXPECT_EQ(kind_of(out, "timeseries_thumb"), "xy");
  EXPECT_EQ(kind_of(out, "rom"), "box");
  EXPECT_EQ(kind_of(out, "rom_pooled"), "box");

  // Filtered (SPEC §4, 5 Hz): the held posture is a constant, which a low-pass keeps.
  const JobOutput filtered = run_checked(
      "joint-angles",
      {{"include_series", true}, {"example_trial", {{"participant", "P02"}, {"movement", "G1"}}}});
  const json& trials = filtered.result.at("trials");
  const auto g1 = std::find_if(trials.begin(), trials.end(), [](const json& t) {
    return t.at("participant") == "P02" && t.at("movement") == "G1" && t.at("trial") == 2;
  });
  ASSERT_NE(g1, trials.end());
  const Dofs held = angles_at("P02", 3, 2, kFrames - 1);
  for (std::size_t d = 0; d < 21; ++d)  // 0.5 s after the move: its transient is gone
    EXPECT_NEAR(g1->at("dof_deg").at(kSpecDofs[d]).back().get<double>(), held[d], 0.01)
        << kSpecDofs[d];
  EXPECT_EQ(g1->at("t").size(), static_cast<std::size_t>(kFrames));
}

// Paper Table 1 (SPEC §10): measured = the set angle of the jig; error = measured − set.
TEST_F(JobStudy, ValidationMeasuresTheJigsSetAngles) {
  const Dofs jig = jig_posture();
  json set = json::object();
  for (const std::size_t d : {0u, 1u, 2u, 5u, 6u, 17u, 18u}) set[kSpecDofs[d]] = jig[d];
  set["I_PIP_flexion"] = jig[7] + 2.0;  // the jig read 2° off
  const JobOutput out =
      run_checked("validation", {{"fixtures", {{{"movement", "J1"}, {"set_deg", set}}}},
                                 {"window", {{"from_s", 0.2}, {"to_s", 0.9}}}});
  const json& rows = out.result.at("rows");
  ASSERT_EQ(rows.size(), 2u * set.size());  // P02's two J1 trials
  for (const json& row : rows) {
    EXPECT_EQ(row.at("participant"), "P02");
    const std::string dof = row.at("dof");
    const std::size_t d = spec_dof_index(dof);
    ASSERT_LT(d, 21u) << dof;
    const double scale = row.at("trial") == 2 ? 1.1 : 1.0;
    EXPECT_NEAR(row.at("measured_deg").get<double>(), scale * jig[d], 1e-9) << dof;
    EXPECT_NEAR(row.at("error_deg").get<double>(),
                row.at("measured_deg").get<double>() - row.at("set_deg").get<double>(), 1e-12);
  }
  // The worst error: the second trial holds the jig ×1.1 (I_PIP: 49.5 set as 47).
  double worst = 0;
  for (const auto& [name, value] : set.items()) {
    const std::size_t d = spec_dof_index(name);
    worst = std::max({worst, std::abs(jig[d] - value.get<double>()),
                      std::abs(1.1 * jig[d] - value.get<double>())});
  }
  EXPECT_NEAR(out.result.at("max_abs_error_deg").get<double>(), worst, 1e-9);
  ASSERT_EQ(out.tables.size(), 1u);
  EXPECT_EQ(std::count(out.tables[0].second.begin(), out.tables[0].second.end(), '\n'),
            static_cast<long>(rows.size() + 1));  // a header, a line per row

  // The window: a movement's held part (from 0.6 s, after its 0.5 s move), each participant's
  // own posture; from the start, the move is in the mean.
  const json dofs{"I_MCP_flexion", "I_MCP_abduction", "T_CMC_rotation"};
  json g1 = json::object();
  for (const auto& d : dofs) g1[d.get<std::string>()] = 0;
  const auto measured = [&](double from_s) {
    const JobOutput o = run_job(
        "validation",
        {{"fixtures", {{{"movement", "G1"}, {"set_deg", g1}}}}, {"window", {{"from_s", from_s}}}},
        input());
    return o.result.at("rows");
  };
  const json held = measured(0.6), whole = measured(0.0);
  ASSERT_EQ(held.size(), 2u * 2u * dofs.size());  // P01's and P02's two G1 trials
  for (std::size_t i = 0; i < held.size(); ++i) {
    const json& row = held[i];
    const std::string dof = row.at("dof");
    const std::size_t d = spec_dof_index(dof);
    const Dofs p = angles_at(row.at("participant").get<std::string>(), 3,
                             row.at("trial").get<int>(), kFrames - 1);
    EXPECT_NEAR(row.at("measured_deg").get<double>(), p[d], 1e-9) << row.dump();
    if (std::abs(p[d]) > 4) {  // the mean over the move is nearer the flat start (≈ ¾ of it)
      EXPECT_LT(std::abs(whole[i].at("measured_deg").get<double>()), std::abs(p[d]) - 0.5)
          << whole[i].dump();
    }
  }

  // A DoF that SPEC §1 does not name is refused where it is.
  try {
    run_job("validation",
            {{"fixtures", {{{"movement", "J1"}, {"set_deg", {{"I_PIP_abduction", 0}}}}}}}, input());
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_EQ(e.field(), "/fixtures/0/set_deg/I_PIP_abduction");
  }
}

// The covariance (ddof 1, as scikit-learn's PCA) of P01's flexion angles (rad) over `movements`:
// for rotations about one axis, SPEC §5's x = log(conj(μ) ⊗ q) is θ − θ_μ, so this is the
// covariance PCA decomposes, restricted to the Y components.
Eigen::MatrixXd flexion_covariance(const std::vector<std::size_t>& movements, Eigen::Index& n,
                                   Eigen::MatrixXd* theta_out = nullptr) {
  std::vector<Eigen::VectorXd> rows;
  for (const std::size_t m : movements)
    for (int rep = 1; rep <= 2; ++rep)
      for (int f = 0; f < kFrames; ++f) {
        const Dofs p = angles_at("P01", m, rep, f);
        Eigen::VectorXd theta(15);
        for (int j = 0; j < 15; ++j)
          theta[j] = p[static_cast<std::size_t>(kSpecJoints[j].flexion)] / kDegPerRad;
        rows.push_back(theta);
      }
  n = static_cast<Eigen::Index>(rows.size());
  Eigen::MatrixXd x(n, 15);
  for (Eigen::Index i = 0; i < n; ++i) x.row(i) = rows[static_cast<std::size_t>(i)].transpose();
  if (theta_out) *theta_out = x;
  const Eigen::MatrixXd c = x.rowwise() - x.colwise().mean();
  return c.transpose() * c / static_cast<double>(n - 1);
}

// SPEC §5, §10: per participant and pooled, per group; the variance ratios descending and summing
// to 1, the components orthonormal with their sign rule, the RMSE falling with k; P01's two
// synergies found exactly: two components, their directions, variances, RMSE and eigenpostures.
TEST_F(JobStudy, PcaFindsTheTwoSynergiesOfTheFirstParticipant) {
  const JobOutput out = run_checked(
      "pca", {{"by", "both"}, {"filter_hz", nullptr}, {"max_k", 6}, {"eigenpostures", 2}});
  const json& results = out.result.at("results");
  const std::map<std::string, std::vector<std::size_t>> groups{
      {"combined", {0, 1, 2, 3, 4}}, {"postures", {0, 1, 2}}, {"grasps", {3, 4}}};
  std::map<std::pair<std::string, std::string>, const json*> by;
  for (const json& res : results)
    by[{res.at("participant").get<std::string>(), res.at("group").get<std::string>()}] = &res;
  ASSERT_EQ(by.size(), 9u);  // P01, P02, all × combined, postures, grasps
  // Frames: 100 per trial, 2 trials per movement; P02 also did the jig ("other": combined only).
  const std::map<std::string, std::map<std::string, int>> frames{
      {"P01", {{"combined", 1000}, {"postures", 600}, {"grasps", 400}}},
      {"P02", {{"combined", 1200}, {"postures", 600}, {"grasps", 400}}},
      {"all", {{"combined", 2200}, {"postures", 1200}, {"grasps", 800}}}};
  for (const auto& [key, res] : by) {
    const std::string where = key.first + " " + key.second;
    EXPECT_EQ(res->at("n_samples"), frames.at(key.first).at(key.second)) << where;
    const auto ratio = res->at("explained_variance_ratio").get<std::vector<double>>();
    const auto values = res->at("eigenvalues").get<std::vector<double>>();
    const auto cumulative = res->at("cumulative").get<std::vector<double>>();
    ASSERT_EQ(ratio.size(), 45u);
    ASSERT_EQ(values.size(), 45u);
    double sum = 0, total = 0;
    for (double v : values) total += v;
    for (std::size_t i = 0; i < 45; ++i) {
      EXPECT_GE(ratio[i], 0.0) << where;
      if (i > 0) {
        EXPECT_LE(ratio[i], ratio[i - 1]) << where << " " << i;
      }
      sum += ratio[i];
      EXPECT_NEAR(cumulative[i], sum, 1e-12) << where;
      EXPECT_NEAR(ratio[i], values[i] / total, 1e-12) << where;
    }
    EXPECT_LE(sum, 1.0 + 1e-12) << where;
    EXPECT_NEAR(sum, 1.0, 1e-12) << where;  // all 45 components
    const json& c = res->at("components");
    ASSERT_EQ(c.size(), 45u);
    Eigen::MatrixXd e(45, 45);
    for (Eigen::Index i = 0; i < 45; ++i) {
      const auto row = c[static_cast<std::size_t>(i)].get<std::vector<double>>();
      ASSERT_EQ(row.size(), 45u);
      for (Eigen::Index k = 0; k < 45; ++k) e(i, k) = row[static_cast<std::size_t>(k)];
      Eigen::Index largest = 0;
      e.row(i).cwiseAbs().maxCoeff(&largest);
      EXPECT_GT(e(i, largest), 0.0) << where << " PC " << i + 1;  // SPEC §5's sign
    }
    EXPECT_LT((e * e.transpose() - Eigen::MatrixXd::Identity(45, 45)).cwiseAbs().maxCoeff(), 1e-9)
        << where;
    const auto rmse = res->at("reconstruction_rmse_deg").get<std::vector<double>>();
    ASSERT_EQ(rmse.size(), 6u);
    for (std::size_t k = 1; k < rmse.size(); ++k) EXPECT_LE(rmse[k], rmse[k - 1] + 1e-9) << where;
    EXPECT_EQ(res->at("eigenpostures").size(), 2u);
  }

  for (const auto& [group, movements] : groups) {
    const json& res = *by.at({"P01", group});
    Eigen::Index n = 0;
    Eigen::MatrixXd theta;
    const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(
        flexion_covariance(movements, n, &theta));
    const Eigen::VectorXd lambda = eig.eigenvalues().reverse();  // descending
    const auto values = res.at("eigenvalues").get<std::vector<double>>();
    for (std::size_t i = 0; i < 2; ++i)
      EXPECT_NEAR(values[i], lambda[static_cast<Eigen::Index>(i)], 1e-9 * lambda[0]) << group;
    for (std::size_t i = 2; i < 45; ++i) EXPECT_LT(values[i], 1e-12 * lambda[0]) << group << i;
    const auto ratio = res.at("explained_variance_ratio").get<std::vector<double>>();
    EXPECT_NEAR(ratio[0] + ratio[1], 1.0, 1e-12) << group;
    // The components: on the joints' Y components only, the covariance's eigenvectors.
    for (Eigen::Index i = 0; i < 2; ++i) {
      const auto pc = res.at("components")[static_cast<std::size_t>(i)].get<std::vector<double>>();
      Eigen::VectorXd v = eig.eigenvectors().col(14 - i);
      Eigen::Index largest = 0;
      v.cwiseAbs().maxCoeff(&largest);
      if (v[largest] < 0) v = -v;
      for (int j = 0; j < 15; ++j) {
        EXPECT_NEAR(pc[static_cast<std::size_t>(3 * j + 1)], v[j], 1e-7) << group << " PC" << i;
        EXPECT_NEAR(pc[static_cast<std::size_t>(3 * j)], 0.0, 1e-9) << group;
        EXPECT_NEAR(pc[static_cast<std::size_t>(3 * j + 2)], 0.0, 1e-9) << group;
      }
    }
    // Eq. 6 with one component: |θ − θ̂| per joint, the second component's variance left out.
    const auto rmse = res.at("reconstruction_rmse_deg").get<std::vector<double>>();
    const double nd = static_cast<double>(n);
    EXPECT_NEAR(rmse[0], std::sqrt(lambda[1] * (nd - 1) / (nd * 15)) * kDegPerRad, 1e-6) << group;
    EXPECT_LT(rmse[1], 1e-6) << group;
    // Eq. 9–10: the mean posture (Markley's mean of rotations about Y: the principal direction
    // of the half-angles' (cos, sin)) moved by ±2σ along PC 1.
    const json& ep = res.at("eigenpostures")[0];
    Eigen::VectorXd v1 = eig.eigenvectors().col(14);
    Eigen::Index largest = 0;
    v1.cwiseAbs().maxCoeff(&largest);
    if (v1[largest] < 0) v1 = -v1;
    for (int j = 0; j < 15; ++j) {
      Eigen::Matrix2d m = Eigen::Matrix2d::Zero();
      for (Eigen::Index i = 0; i < n; ++i) {
        const Eigen::Vector2d h(std::cos(theta(i, j) / 2), std::sin(theta(i, j) / 2));
        m += h * h.transpose();
      }
      const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> mean(m);
      Eigen::Vector2d h = mean.eigenvectors().col(1);  // the largest eigenvalue's
      if (h[0] < 0) h = -h;                            // w ≥ 0 (SPEC §2)
      const double mu_wrapped = 2 * std::atan2(h[1], h[0]);
      const char* dof = kSpecDofs[kSpecJoints[j].flexion];
      EXPECT_NEAR(res.at("mean_posture_deg").at(dof).get<double>(), mu_wrapped * kDegPerRad, 1e-6)
          << group << " " << dof;
      const double spread = 2 * std::sqrt(lambda[0]) * v1[j];
      EXPECT_NEAR(ep.at("plus_deg").at(dof).get<double>(), (mu_wrapped + spread) * kDegPerRad, 1e-6)
          << group << " " << dof;
      EXPECT_NEAR(ep.at("minus_deg").at(dof).get<double>(), (mu_wrapped - spread) * kDegPerRad,
                  1e-6)
          << group << " " << dof;
    }
  }
  const std::set<std::string> figures = names_of(out.result.at("figures"));
  for (const char* f : {"scree", "rmse_vs_k", "eigenposture_1", "eigenposture_2"})
    EXPECT_TRUE(figures.count(f)) << f;
  EXPECT_EQ(kind_of(out, "scree"), "xy");
  EXPECT_EQ(kind_of(out, "eigenposture_1"), "hand");
  EXPECT_EQ(out.result.at("tables"), (json{"explained_variance", "reconstruction_rmse"}));
}

// SPEC §5, §10: a row per participant, representation, architecture and k; scored on the trial
// split. PCA beside them on the same split reconstructs P01's held-out trials exactly with k = 2
// (they lie in the plane of its two synergies).

}  // namespace
}  // namespace handlab::api::jobs_test
