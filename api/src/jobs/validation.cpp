// The `validation` job (paper Table 1; result names SPEC §10): trials recorded on a jig at set
// angles; per trial and DoF the measured angle is the Euler angle of the Markley mean of the
// joint's quaternions over the still window.
#include <handlab/analysis/average.h>
#include <handlab/analysis/rotation.h>
#include <handlab/api/errors.h>
#include <handlab/api/io/csv.h>
#include <handlab/api/jobs.h>
#include <handlab/api/joints.h>

#include <cmath>
#include <numbers>

#include "common.h"

namespace handlab::api {
namespace {

using analysis::kJoints;
using nlohmann::json;

std::optional<int> dof_index(const std::string& name) {
  for (int d = 0; d < analysis::kDisplayDofs; ++d)
    if (analysis::kDisplayDofTable[static_cast<std::size_t>(d)].name == name) return d;
  return std::nullopt;
}

}  // namespace

JobOutput run_validation_job(const json& given, const JobInput& input, const JobControl& control) {
  json params = job_params("validation", given);
  const double from = params["window"].value("from_s", 0.0);
  const double to = params["window"].value("to_s", std::numeric_limits<double>::infinity());
  for (std::size_t i = 0; i < params["fixtures"].size(); ++i)
    for (const auto& [name, value] : params["fixtures"][i]["set_deg"].items())
      if (!dof_index(name))
        throw InputError("params", 0, "/fixtures/" + std::to_string(i) + "/set_deg/" + name,
                         "'" + name + "' is not one of the 21 DoF");
  const auto joints = job_joints(input, detail::filter_param(params), control, 0.8);

  json rows = json::array();
  double worst = 0;
  std::string csv = "participant,movement,trial,dof,set_deg,measured_deg,error_deg\n";
  figures::Series measured{"measured", {}, {}, figures::Mark::points};
  for (std::size_t i = 0; i < input.trials.size(); ++i) {
    const auto& t = input.trials[i].samples;
    const auto fixture =
        std::find_if(params["fixtures"].begin(), params["fixtures"].end(),
                     [&](const json& f) { return f["movement"] == t.id.movement; });
    if (fixture == params["fixtures"].end()) continue;
    // The joint's quaternions in the window, per joint.
    std::vector<Eigen::Index> frames;
    for (std::size_t f = 0; f < t.t.size(); ++f)
      if (t.t[f] >= from && t.t[f] <= to) frames.push_back(static_cast<Eigen::Index>(f));
    if (frames.empty())
      throw InputError(input.source, t.first_line, "t",
                       io::describe(t.id) + " has no frame in the still window");
    analysis::Quats means(kJoints, 4);
    analysis::Quats column(static_cast<Eigen::Index>(frames.size()), 4);
    for (int j = 0; j < kJoints; ++j) {
      for (std::size_t k = 0; k < frames.size(); ++k)
        column.row(static_cast<Eigen::Index>(k)) = joints[i].row(frames[k] * kJoints + j);
      const auto mu = analysis::markley_mean(column);
      if (!mu)
        throw InputError(input.source, t.first_line, "",
                         io::describe(t.id) + ": joint " +
                             std::string(analysis::kJointTable[static_cast<std::size_t>(j)].name) +
                             " has no unique mean over the window");
      means.row(j) = mu->transpose();
    }
    analysis::Vec3s euler;
    analysis::euler_xzy(means, euler);
    const auto mean_dofs = display_dofs_deg(euler);
    for (const auto& [name, set] : (*fixture)["set_deg"].items()) {
      const double m = mean_dofs[static_cast<std::size_t>(*dof_index(name))][0];
      const double s = set.get<double>(), error = m - s;
      worst = std::max(worst, std::abs(error));
      rows.push_back({{"participant", t.id.participant},
                      {"movement", t.id.movement},
                      {"trial", t.id.trial},
                      {"dof", name},
                      {"set_deg", s},
                      {"measured_deg", m},
                      {"error_deg", error}});
      csv += t.id.participant + "," + t.id.movement + "," + std::to_string(t.id.trial) + "," +
             name + ",";
      io::append_fixed(csv, s, 6);
      csv += ',';
      io::append_fixed(csv, m, 6);
      csv += ',';
      io::append_fixed(csv, error, 6);
      csv += '\n';
      measured.x.push_back(s);
      measured.y.push_back(m);
    }
  }
  if (rows.empty())
    throw InputError("params", 0, "/fixtures", "no input trial is of a fixture movement");

  figures::Figure f;
  f.name = "validation";
  f.title =
      "Set against measured angles (max |error| " + std::to_string(worst).substr(0, 5) + " deg)";
  f.x = {"set angle (deg)", std::nullopt, std::nullopt, false, false};
  f.y = {"measured angle (deg)", std::nullopt, std::nullopt, false, false};
  const auto [lo, hi] = std::minmax_element(measured.x.begin(), measured.x.end());
  f.series.push_back({"ideal", {*lo, *hi}, {*lo, *hi}, figures::Mark::line});
  f.series.push_back(std::move(measured));

  JobOutput out;
  out.figures.push_back(std::move(f));
  out.tables.emplace_back("validation", std::move(csv));
  out.result = {{"job", "validation"},
                {"params", params},
                {"rows", std::move(rows)},
                {"max_abs_error_deg", worst}};
  return out;
}

}  // namespace handlab::api
