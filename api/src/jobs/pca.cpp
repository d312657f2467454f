// The `pca` job (SPEC §5, result names §10): per participant and/or pooled, per task group,
// PCA on the exponential maps of the (filtered) joint quaternions.
#include <handlab/analysis/pca.h>
#include <handlab/analysis/rotation.h>
#include <handlab/api/errors.h>
#include <handlab/api/io/csv.h>
#include <handlab/api/jobs.h>
#include <handlab/api/joints.h>

#include <iterator>
#include <map>
#include <numbers>

#include "common.h"

namespace handlab::api {
namespace {

using analysis::kJoints;
using nlohmann::json;

// The 21 display DoF (SPEC §1) of one posture given as joint quaternions, degrees.
json posture_deg(const std::array<analysis::Quat, kJoints>& joints) {
  analysis::Quats q(kJoints, 4);
  for (int j = 0; j < kJoints; ++j) q.row(j) = joints[static_cast<std::size_t>(j)].transpose();
  analysis::Vec3s euler;
  analysis::euler_xzy(q, euler);
  const auto dofs = display_dofs_deg(euler);
  json out = json::object();
  for (std::size_t d = 0; d < dofs.size(); ++d)
    out[std::string(analysis::kDisplayDofTable[d].name)] = dofs[d][0];
  return out;
}

std::vector<double> to_vector(const Eigen::VectorXd& v) { return {v.data(), v.data() + v.size()}; }

bool in_group(const std::string& group, const std::string& kind) {
  return group == "combined" || (group == "postures" && kind == "posture") ||
         (group == "grasps" && kind == "grasp");
}

// The numbers behind the scree and RMSE figures, one row per participant, group and component:
// what a lab pastes into its own tables (12 decimals, trailing zeros trimmed).
std::vector<std::pair<std::string, std::string>> pca_tables(const json& results) {
  std::string evr = "participant,group,component,eigenvalue,explained_variance_ratio,cumulative\n";
  std::string rmse = "participant,group,k,reconstruction_rmse_deg\n";
  for (const json& r : results) {
    const std::string who =
        r.at("participant").get<std::string>() + "," + r.at("group").get<std::string>() + ",";
    const json &values = r.at("eigenvalues"), &ratios = r.at("explained_variance_ratio"),
               &cumulative = r.at("cumulative"), &errors = r.at("reconstruction_rmse_deg");
    for (std::size_t i = 0; i < ratios.size(); ++i) {
      evr += who + std::to_string(i + 1);
      for (const json* column : {&values, &ratios, &cumulative}) {
        evr += ',';
        io::append_fixed(evr, (*column)[i].get<double>(), 12);
      }
      evr += '\n';
    }
    for (std::size_t k = 0; k < errors.size(); ++k) {
      rmse += who + std::to_string(k + 1) + ",";
      io::append_fixed(rmse, errors[k].get<double>(), 12);
      rmse += '\n';
    }
  }
  return {{"explained_variance", std::move(evr)}, {"reconstruction_rmse", std::move(rmse)}};
}

}  // namespace

// Fig. 11 and the PCA part of Fig. 13: per task group, the explained variance of the first
// components and the reconstruction RMSE against k, of the pooled PCA when there is one, else
// averaged over participants.
std::vector<figures::Figure> pca_figures(const json& results,
                                         const std::vector<std::string>& groups) {
  figures::Figure scree, rmse;
  scree.name = "scree";
  scree.title = "Explained variance per principal component";
  scree.x = {"principal component", 1, 10, false, true};
  scree.y = {"explained variance ratio", std::nullopt, std::nullopt, true, false};
  rmse.name = "rmse_vs_k";
  rmse.title = "Reconstruction error with k components";
  rmse.x = {"components kept (k)", std::nullopt, std::nullopt, false, true};
  rmse.y = {"reconstruction RMSE (deg)", 0.0, std::nullopt, false, false};
  bool pooled = false;
  for (const auto& r : results) pooled = pooled || r.at("participant") == "all";
  for (const std::string& group : groups) {
    std::vector<double> evr(10, 0.0), err;
    int n = 0;
    for (const auto& r : results) {
      if (r.at("group") != group || (pooled != (r.at("participant") == "all"))) continue;
      const auto e = r.at("explained_variance_ratio").get<std::vector<double>>();
      const auto k = r.at("reconstruction_rmse_deg").get<std::vector<double>>();
      for (std::size_t i = 0; i < evr.size() && i < e.size(); ++i) evr[i] += e[i];
      if (err.empty()) err.assign(k.size(), 0.0);
      for (std::size_t i = 0; i < err.size() && i < k.size(); ++i) err[i] += k[i];
      ++n;
    }
    if (n == 0) continue;
    for (auto& v : evr) v /= n;
    for (auto& v : err) v /= n;
    std::vector<double> pcs(evr.size()), ks(err.size());
    for (std::size_t i = 0; i < pcs.size(); ++i) pcs[i] = static_cast<double>(i + 1);
    for (std::size_t i = 0; i < ks.size(); ++i) ks[i] = static_cast<double>(i + 1);
    scree.series.push_back({group, pcs, evr, figures::Mark::line_points});
    rmse.series.push_back({group, ks, err, figures::Mark::line_points});
  }
  const std::string who = pooled ? " (pooled)" : " (mean over participants)";
  scree.title += who;
  rmse.title += who;
  std::vector<figures::Figure> out{scree, rmse};
  // Fig. 12: the eigenpostures of the pooled (else the first) combined PCA, ±c·σ about the mean,
  // as eigenposture_PC; beside a pooled one, each participant's as eigenposture_CODE_PC.
  const auto posture = [](const json& dofs) {
    std::array<double, 21> p{};
    for (std::size_t d = 0; d < p.size(); ++d)
      p[d] = dofs.at(std::string(analysis::kDisplayDofTable[d].name)).get<double>();
    return p;
  };
  std::vector<figures::Figure> participants;  // after the headline ones
  bool first = true;
  for (const auto& r : results) {
    if (r.at("group") != "combined") continue;
    const std::string code = r.at("participant");
    const bool headline = pooled ? code == "all" : first;
    first = false;
    if (!headline && !pooled) continue;
    for (const auto& e : r.at("eigenpostures")) {
      const std::string pc = std::to_string(e.at("pc").get<int>());
      figures::Figure f;
      f.name = "eigenposture_" + (headline ? pc : code + "_" + pc);
      f.kind = figures::FigureKind::hand;
      f.title = "PC " + pc + " of " + (code == "all" ? "all participants pooled" : code) +
                ": mean posture ± c·σ";
      f.hands = {{"mean", posture(r.at("mean_posture_deg"))},
                 {"+c·σ", posture(e.at("plus_deg"))},
                 {"−c·σ", posture(e.at("minus_deg"))}};
      f.height = 380;
      (headline ? out : participants).push_back(std::move(f));
    }
  }
  std::move(participants.begin(), participants.end(), std::back_inserter(out));
  return out;
}

JobOutput run_pca_job(const json& given, const JobInput& input, const JobControl& control) {
  json params = job_params("pca", given);
  const auto max_k = params.at("max_k").get<Eigen::Index>();
  const auto n_eigen = params.at("eigenpostures").get<Eigen::Index>();
  const double c = params.at("eigenposture_c").get<double>();

  const std::vector<analysis::Quats> joints =
      job_joints(input, detail::filter_param(params), control, 0.5);

  // The sets to decompose: (participant or "all") × group.
  std::vector<std::string> participants;
  const std::string by = params.at("by");
  if (by != "pooled")
    for (const auto& t : input.trials)
      if (std::find(participants.begin(), participants.end(), t.samples.id.participant) ==
          participants.end())
        participants.push_back(t.samples.id.participant);
  if (by != "participant") participants.push_back("all");
  const auto groups = params.at("groups").get<std::vector<std::string>>();

  json results = json::array();
  const double sets = static_cast<double>(participants.size() * groups.size());
  int done = 0;
  for (const std::string& who : participants)
    for (const std::string& group : groups) {
      control.check();
      Eigen::Index rows = 0;
      for (std::size_t i = 0; i < input.trials.size(); ++i)
        if ((who == "all" || input.trials[i].samples.id.participant == who) &&
            in_group(group, input.trials[i].kind))
          rows += joints[i].rows();
      if (rows / kJoints < 2) continue;  // e.g. no grasps in this recording
      analysis::Quats q(rows, 4);
      Eigen::Index at = 0;
      for (std::size_t i = 0; i < input.trials.size(); ++i)
        if ((who == "all" || input.trials[i].samples.id.participant == who) &&
            in_group(group, input.trials[i].kind)) {
          q.middleRows(at, joints[i].rows()) = joints[i];
          at += joints[i].rows();
        }
      analysis::ExpmapFeatures f;
      try {
        f = analysis::expmap_features(q);
      } catch (const std::invalid_argument& e) {
        throw InputError(input.source, 0, "",
                         "participant " + who + ", " + group + ": " + e.what());
      }
      const analysis::Pca pca = analysis::fit_pca(f.x);
      control.check();
      const std::vector<double> rmse = analysis::reconstruction_rmse_deg(q, f, pca, max_k);
      Eigen::VectorXd cumulative = pca.explained_variance_ratio;
      for (Eigen::Index i = 1; i < cumulative.size(); ++i) cumulative[i] += cumulative[i - 1];
      json components = json::array();
      for (Eigen::Index i = 0; i < pca.components.rows(); ++i)
        components.push_back(std::vector<double>(
            pca.components.row(i).data(), pca.components.row(i).data() + pca.components.cols()));
      json eigenpostures = json::array();
      for (Eigen::Index i = 0; i < std::min<Eigen::Index>(n_eigen, pca.components.rows()); ++i)
        eigenpostures.push_back(
            {{"pc", i + 1},
             {"plus_deg", posture_deg(analysis::eigenposture(f, pca, i, c))},
             {"minus_deg", posture_deg(analysis::eigenposture(f, pca, i, -c))}});
      results.push_back({{"participant", who},
                         {"group", group},
                         {"n_samples", pca.n_samples},
                         {"eigenvalues", to_vector(pca.explained_variance)},
                         {"explained_variance_ratio", to_vector(pca.explained_variance_ratio)},
                         {"cumulative", to_vector(cumulative)},
                         {"reconstruction_rmse_deg", rmse},
                         {"components", std::move(components)},
                         {"mean_posture_deg", posture_deg(f.mu)},
                         {"eigenpostures", std::move(eigenpostures)},
                         {"hemisphere_flips", f.hemisphere_flips}});
      control.progress(0.5 + 0.5 * ++done / sets, "PCA of " + who + ", " + group);
    }
  if (results.empty())
    throw InputError(input.source, 0, "", "no participant and group had 2 or more frames");
  JobOutput out;
  out.figures = pca_figures(results, groups);
  out.tables = pca_tables(results);
  out.result = {{"job", "pca"}, {"params", params}, {"results", std::move(results)}};
  return out;
}

}  // namespace handlab::api
