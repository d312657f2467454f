// The `joint-angles` job (SPEC §1–2, §4; result names §10): the 21 display DoF of every trial,
// their range of motion over the inputs and per participant, a trial's time series (paper
// Fig. 9, one figure per digit) and the range of motion as box plots: per participant (`rom`), and
// pooled without outliers as the paper's Fig. 10 (`rom_pooled`).
#include <handlab/analysis/rotation.h>
#include <handlab/api/errors.h>
#include <handlab/api/jobs.h>
#include <handlab/api/joints.h>

#include <cmath>
#include <map>
#include <numbers>

#include "common.h"

namespace handlab::api {
namespace {

using analysis::kDisplayDofs;
using analysis::kJoints;
using nlohmann::json;

// The 21 display DoF of each frame, degrees: dof[d][frame].
std::array<std::vector<double>, kDisplayDofs> dof_series(const analysis::Quats& joints) {
  analysis::Vec3s euler;
  analysis::euler_xzy(joints, euler);
  return display_dofs_deg(euler);
}

// SPEC §10: min, q1, median, q3, max (numpy's linear quartiles), mean, sd (population).
json rom_stats(const std::vector<double>& v) {
  const figures::Box b = figures::box_of(v, "", "");
  double mean = 0;
  for (double x : v) mean += x;
  mean /= static_cast<double>(v.size());
  double ss = 0;
  for (double x : v) ss += (x - mean) * (x - mean);
  return {{"min", *std::min_element(v.begin(), v.end())},
          {"q1", b.q1},
          {"median", b.median},
          {"q3", b.q3},
          {"max", *std::max_element(v.begin(), v.end())},
          {"mean", mean},
          {"sd", std::sqrt(ss / static_cast<double>(v.size()))}};
}

// The digits' DoF for the time-series figures, in kDisplayDofTable order.
constexpr std::pair<const char*, const char*> kDigits[] = {
    {"thumb", "T_"}, {"index", "I_"}, {"middle", "M_"}, {"ring", "R_"}, {"little", "L_"}};

}  // namespace

JobOutput run_joint_angles_job(const json& given, const JobInput& input,
                               const JobControl& control) {
  json params = job_params("joint-angles", given);
  const std::vector<analysis::Quats> joints =
      job_joints(input, detail::filter_param(params), control, 0.8);

  std::size_t example = 0;
  std::string example_note;
  if (params.contains("example_trial")) {
    const auto& e = params.at("example_trial");  // its movement, maybe a participant and trial
    const auto it = std::find_if(input.trials.begin(), input.trials.end(), [&](const JobTrial& t) {
      return t.samples.id.movement == e.at("movement") &&
             e.value("participant", t.samples.id.participant) == t.samples.id.participant &&
             e.value("trial", t.samples.id.trial) == t.samples.id.trial;
    });
    // A movement alone (a preset's) falls back to the first trial; a trial named in full must be
    // there.
    if (it == input.trials.end() && (e.contains("participant") || e.contains("trial")))
      throw InputError("params", 0, "/example_trial", "no trial " + e.dump() + " in the input");
    if (it == input.trials.end())
      example_note = "no trial of " + e.at("movement").get<std::string>() +
                     " in the input: the first trial is drawn";
    else
      example = static_cast<std::size_t>(it - input.trials.begin());
  }

  std::array<std::vector<double>, kDisplayDofs> all;
  std::map<std::string, std::array<std::vector<double>, kDisplayDofs>> by_participant;
  json trials = json::array();
  std::array<std::vector<double>, kDisplayDofs> example_series;
  for (std::size_t i = 0; i < input.trials.size(); ++i) {
    control.check();
    const auto& id = input.trials[i].samples.id;
    const auto series = dof_series(joints[i]);
    auto& mine = by_participant[id.participant];
    for (std::size_t d = 0; d < series.size(); ++d) {
      all[d].insert(all[d].end(), series[d].begin(), series[d].end());
      mine[d].insert(mine[d].end(), series[d].begin(), series[d].end());
    }
    json t{{"participant", id.participant},
           {"movement", id.movement},
           {"trial", id.trial},
           {"frames", series[0].size()}};
    if (params.at("include_series").get<bool>()) {
      json dof = json::object();
      for (std::size_t d = 0; d < series.size(); ++d)
        dof[std::string(analysis::kDisplayDofTable[d].name)] = series[d];
      t["t"] = input.trials[i].samples.t;
      t["dof_deg"] = std::move(dof);
    }
    trials.push_back(std::move(t));
    if (i == example) example_series = series;
  }
  control.progress(0.9, "range of motion");

  json rom = json::object(), rom_by_participant = json::object();
  for (std::size_t d = 0; d < all.size(); ++d) {
    const std::string name(analysis::kDisplayDofTable[d].name);
    rom[name] = rom_stats(all[d]);
    for (const auto& [who, dofs] : by_participant)
      rom_by_participant[who][name] = rom_stats(dofs[d]);
  }

  JobOutput out;
  const JobTrial& ex = input.trials[example];
  const double rate = ex.rate_hz;
  for (const auto& [digit, prefix] : kDigits) {
    figures::Figure f;
    f.name = std::string("timeseries_") + digit;
    f.title = "Joint angles of the " + std::string(digit) + ", " + io::describe(ex.samples.id);
    f.x = {"time (s)", 0.0, std::nullopt, false, false};
    f.y = {"angle (deg)", std::nullopt, std::nullopt, false, false};
    for (std::size_t d = 0; d < example_series.size(); ++d) {
      const std::string name(analysis::kDisplayDofTable[d].name);
      if (name.rfind(prefix, 0) != 0) continue;
      std::vector<double> t(example_series[d].size());
      for (std::size_t k = 0; k < t.size(); ++k)
        t[k] = k < ex.samples.t.size() ? ex.samples.t[k] : static_cast<double>(k) / rate;
      f.series.push_back({name, std::move(t), example_series[d], figures::Mark::line});
    }
    out.figures.push_back(std::move(f));
  }
  figures::Figure box;
  box.name = "rom";
  box.kind = figures::FigureKind::box;
  box.title = "Range of motion of the 21 DoF";
  box.y = {"angle (deg)", std::nullopt, std::nullopt, false, false};
  box.width = 900;
  box.height = 480;
  for (const auto& [who, dofs] : by_participant)
    for (std::size_t d = 0; d < dofs.size(); ++d)
      box.boxes.push_back(
          figures::box_of(dofs[d], std::string(analysis::kDisplayDofTable[d].name), who));
  out.figures.push_back(box);
  // Fig. 10 as the paper draws it: every participant and trial pooled, outliers not drawn.
  box.name = "rom_pooled";
  box.title = "Range of motion of the 21 DoF, all participants pooled (outliers not drawn)";
  box.boxes.clear();
  for (std::size_t d = 0; d < all.size(); ++d) {
    figures::Box b = figures::box_of(all[d], std::string(analysis::kDisplayDofTable[d].name), "");
    b.outliers.clear();
    b.outlier_count = 0;
    box.boxes.push_back(std::move(b));
  }
  out.figures.push_back(std::move(box));
  out.result = {{"job", "joint-angles"},
                {"params", params},
                {"rom", std::move(rom)},
                {"rom_by_participant", std::move(rom_by_participant)},
                {"trials", std::move(trials)}};
  if (!example_note.empty()) out.result["example_trial"] = example_note;
  return out;
}

}  // namespace handlab::api
