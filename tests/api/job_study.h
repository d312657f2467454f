#pragma once
// The job tests' study (jobs_test.cpp, jobs_learning_test.cpp): two participants, a protocol,
// sessions with both boresight stages, accepted trials and a rejected attempt, stored through
// storage's functions from postures set here (SPEC §1 restated, Eigen's AngleAxis rotations), so
// that every expected number comes from these postures by formulas written in the tests, never
// from HandLab's own output.
#include <gtest/gtest.h>
#include <handlab/api/errors.h>
#include <handlab/api/jobs.h>
#include <handlab/storage/access.h>
#include <handlab/storage/analysis.h>
#include <handlab/storage/study.h>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <map>
#include <numbers>
#include <set>
#include <string>
#include <vector>

#include "test_database.h"

namespace handlab::api::jobs_test {

using nlohmann::json;
constexpr double kPi = std::numbers::pi;
constexpr double kDegPerRad = 180.0 / kPi;

// SPEC §1, restated: the 21 display DoF (J1..J21) and the 15 joints with their parent and child
// stations and their display DoF (indices into kSpecDofs; -1 where the joint has none).
const char* const kSpecDofs[21] = {
    "T_CMC_flexion",   "T_CMC_abduction", "T_CMC_rotation", "T_MCP_flexion",   "T_IP_flexion",
    "I_MCP_flexion",   "I_MCP_abduction", "I_PIP_flexion",  "I_DIP_flexion",   "M_MCP_flexion",
    "M_MCP_abduction", "M_PIP_flexion",   "M_DIP_flexion",  "R_MCP_flexion",   "R_MCP_abduction",
    "R_PIP_flexion",   "R_DIP_flexion",   "L_MCP_flexion",  "L_MCP_abduction", "L_PIP_flexion",
    "L_DIP_flexion"};
struct SpecJoint {
  const char* name;
  int parent, child;
  int flexion, abduction, rotation;
};
constexpr SpecJoint kSpecJoints[15] = {
    {"T_CMC", 1, 2, 0, 1, 2},     {"T_MCP", 2, 3, 3, -1, -1},    {"T_IP", 3, 4, 4, -1, -1},
    {"I_MCP", 1, 5, 5, 6, -1},    {"I_PIP", 5, 6, 7, -1, -1},    {"I_DIP", 6, 7, 8, -1, -1},
    {"M_MCP", 1, 8, 9, 10, -1},   {"M_PIP", 8, 9, 11, -1, -1},   {"M_DIP", 9, 10, 12, -1, -1},
    {"R_MCP", 1, 11, 13, 14, -1}, {"R_PIP", 11, 12, 15, -1, -1}, {"R_DIP", 12, 13, 16, -1, -1},
    {"L_MCP", 1, 14, 17, 18, -1}, {"L_PIP", 14, 15, 19, -1, -1}, {"L_DIP", 15, 16, 20, -1, -1}};

using Dofs = std::array<double, 21>;  // degrees, kSpecDofs order

// The index of a DoF name in kSpecDofs; 21 for none.
inline std::size_t spec_dof_index(const std::string& name) {
  return static_cast<std::size_t>(std::find(std::begin(kSpecDofs), std::end(kSpecDofs), name) -
                                  std::begin(kSpecDofs));
}

// P01 moves along two synergies of the fifteen flexions only (no abduction, no thumb rotation):
// every joint then turns about the source's Y axis, its exponential map is (0, θ, 0), and PCA
// of P01's frames has exactly two components (SPEC §5 reduced to the flexion angles).
constexpr double kSynergyA[15] = {20, 10, 15, 40, 50, 30, 40, 55, 30, 35, 50, 25, 30, 45, 20};
constexpr double kSynergyB[15] = {-10, 25, 5, 10, -20, 35, -5, 10, 40, 20, -10, 15, 45, 5, -15};

struct MovementPlan {
  const char* id;
  const char* kind;
  double a, b;  // P01's posture: a·kSynergyA + b·kSynergyB
};
constexpr MovementPlan kMovements[] = {{"A1", "posture", 1.0, 0.0}, {"A2", "posture", 0.0, 1.0},
                                       {"A3", "posture", 0.6, 0.7}, {"G1", "grasp", 1.2, -0.3},
                                       {"G2", "grasp", -0.4, 1.1},  {"J1", "other", 0, 0}};
constexpr int kFrames = 100;  // 1 s at 100 Hz per trial
constexpr double kRateHz = 100.0;
constexpr double kMoveS = 0.5;  // minimum-jerk move from flat, then held

// The jig posture J1 (P02 only): held still for the whole trial, every kind of DoF set.
inline Dofs jig_posture() {
  Dofs p{};
  p[0] = 25, p[1] = 12, p[2] = -18, p[3] = 20, p[4] = 15;  // thumb
  p[5] = 30, p[6] = -8, p[7] = 45, p[8] = 20;              // index
  p[9] = 10, p[10] = 5, p[13] = 35, p[14] = -6, p[17] = 50, p[18] = 9, p[20] = 12;
  return p;
}

// The target of a participant's movement (degrees, before the repetition's scale).
inline Dofs target_of(const std::string& participant, std::size_t movement) {
  const MovementPlan& m = kMovements[movement];
  if (std::string(m.id) == "J1") return jig_posture();
  Dofs p{};
  if (participant == "P01") {
    for (std::size_t j = 0; j < 15; ++j)
      p[static_cast<std::size_t>(kSpecJoints[j].flexion)] = m.a * kSynergyA[j] + m.b * kSynergyB[j];
    return p;
  }
  // P02: every DoF moves (flexions within ±50°, abductions ±15°, the thumb's rotation ±20°).
  for (std::size_t d = 0; d < 21; ++d) {
    const double step = static_cast<double>((7 * d + 13 * movement) % 11) - 4.0;  // −4..6
    p[d] = 8.0 * step;
  }
  for (const auto& j : kSpecJoints) {
    if (j.abduction >= 0) p[static_cast<std::size_t>(j.abduction)] *= 0.3;
    if (j.rotation >= 0) p[static_cast<std::size_t>(j.rotation)] *= 0.4;
  }
  return p;
}

// The set angles of a frame: flat at t = 0, then a minimum-jerk move (10s³ − 15s⁴ + 6s⁵) to the
// target scaled by the repetition (×1.1 for the second), held; the jig trials hold throughout.
inline Dofs angles_at(const std::string& participant, std::size_t movement, int repetition,
                      int frame) {
  const double t = frame / kRateHz;
  double s = std::min(1.0, t / kMoveS);
  s = s * s * s * (10 - 15 * s + 6 * s * s);
  if (std::string(kMovements[movement].id) == "J1") s = 1.0;
  const double scale = s * (repetition == 2 ? 1.1 : 1.0);
  Dofs p = target_of(participant, movement);
  for (double& v : p) v *= scale;
  return p;
}

// SPEC §2: a joint's rotation from its display angles, intrinsic X–Z′–Y″:
// R = Rx(rotation) · Rz(abduction) · Ry(flexion).
inline Eigen::Quaterniond joint_rotation(const SpecJoint& j, const Dofs& p) {
  const auto angle = [&](int dof) {
    return dof < 0 ? 0.0 : p[static_cast<std::size_t>(dof)] / kDegPerRad;
  };
  return Eigen::Quaterniond(Eigen::AngleAxisd(angle(j.rotation), Eigen::Vector3d::UnitX()) *
                            Eigen::AngleAxisd(angle(j.abduction), Eigen::Vector3d::UnitZ()) *
                            Eigen::AngleAxisd(angle(j.flexion), Eigen::Vector3d::UnitY()));
}

// Each sensor's fixed mounting on its segment: what the boresight takes out (SPEC §3).
inline Eigen::Quaterniond mount_of(int station) {
  const Eigen::Vector3d axis = Eigen::Vector3d(1.0, station % 3, 2.0 - station % 2).normalized();
  return Eigen::Quaterniond(Eigen::AngleAxisd(0.05 + 0.07 * station, axis));
}

// The 16 sensors' quaternions (w, x, y, z) of a posture, the hand palm down along +X (SPEC §1):
// segment ⊗ mount with each child segment = parent ⊗ its joint rotation; every fifth sample
// reported as −q, as trackers do.
inline std::array<double, 64> sensor_frame_of(const Dofs& p, int frame) {
  std::array<Eigen::Quaterniond, 17> segment;  // by station
  segment[1] = Eigen::Quaterniond::Identity();
  for (const auto& j : kSpecJoints) segment[j.child] = segment[j.parent] * joint_rotation(j, p);
  std::array<double, 64> out{};
  for (int st = 1; st <= 16; ++st) {
    Eigen::Quaterniond q = segment[st] * mount_of(st);
    const double sign = (frame + st) % 5 == 0 ? -1.0 : 1.0;
    const auto at = static_cast<std::size_t>(st - 1) * 4;
    out[at] = sign * q.w(), out[at + 1] = sign * q.x(), out[at + 2] = sign * q.y();
    out[at + 3] = sign * q.z();
  }
  return out;
}

// numpy's default (linear) quantile of sorted values.
inline double quantile_of_sorted(const std::vector<double>& v, double p) {
  const double pos = p * static_cast<double>(v.size() - 1);
  const auto i = static_cast<std::size_t>(std::floor(pos));
  if (i + 1 >= v.size()) return v.back();
  return v[i] + (pos - static_cast<double>(i)) * (v[i + 1] - v[i]);
}

inline std::set<std::string> names_of(const json& list) {
  const auto v = list.get<std::vector<std::string>>();
  return {v.begin(), v.end()};
}

// The kind of the output's figure `name`, by its JSON name ("" when there is no such figure).
inline std::string kind_of(const JobOutput& out, const std::string& name) {
  for (const auto& f : out.figures)
    if (f.name == name) return figures::to_json(f).at("kind");
  return "";
}

// The participants' movements: P01 all but the jig, P02 all.
inline std::vector<std::size_t> movements_of(const std::string& participant) {
  std::vector<std::size_t> out;
  for (std::size_t m = 0; m < std::size(kMovements); ++m)
    if (participant == "P02" || std::string(kMovements[m].id) != "J1") out.push_back(m);
  return out;
}

// The study of the file's comment, stored in a fresh database (SQLite in memory, or PostgreSQL
// under with_postgres).
class JobStudy : public ::testing::Test {
 protected:
  storage::Database db = storage::Database::open(test::fresh_database());
  std::vector<storage::Id> sessions;

  void SetUp() override {
    json protocol{{"name", "jobtest"},
                  {"rate_hz", kRateHz},
                  {"trials_per_movement", 2},
                  {"trial_duration_s", kFrames / kRateHz},
                  {"movements", json::array()}};
    for (const auto& m : kMovements)
      protocol["movements"].push_back(
          {{"id", m.id}, {"name", std::string("movement ") + m.id}, {"kind", m.kind}});
    storage::Transaction tx(db);
    const storage::Id protocol_id =
        storage::insert_protocol(db, {0, "jobtest", 1, protocol.dump(), ""});
    for (const std::string code : {"P01", "P02"}) {
      storage::Participant who;
      who.code = code;
      storage::Session s;
      s.participant_id = storage::insert_participant(db, who);
      s.protocol_id = protocol_id;
      s.tracker = "test";
      const storage::Id session = storage::insert_session(db, s);
      sessions.push_back(session);
      // Both boresight stages in the flat pose, where each sensor reads its mount; each stage's
      // other stations hold a wrong rotation, which session_boresight must not take.
      for (const int stage : {1, 2}) {
        storage::Boresight b;
        b.session_id = session;
        b.stage = stage;
        const std::array<double, 64> flat = sensor_frame_of(Dofs{}, 1);
        for (int st = 1; st <= 16; ++st) {
          const bool thumb = st >= 2 && st <= 4;  // SPEC §3: stage 2 is the thumb's
          const Eigen::Quaterniond wrong(Eigen::AngleAxisd(0.5, Eigen::Vector3d::UnitZ()));
          for (int c = 0; c < 4; ++c) {
            const auto at = static_cast<std::size_t>(st - 1) * 4 + static_cast<std::size_t>(c);
            const double w[4] = {wrong.w(), wrong.x(), wrong.y(), wrong.z()};
            b.quaternions[at] = thumb == (stage == 2) ? flat[at] : w[c];
          }
        }
        storage::insert_boresight(db, b);
      }
      for (const std::size_t m : movements_of(code))
        for (int rep = 1; rep <= 2; ++rep) {
          // P01's first A1 was rejected and repeated: its samples (a flat hand) are no input.
          if (code == "P01" && m == 0 && rep == 1)
            store_trial(session, code, m, rep, 1, storage::TrialStatus::rejected);
          store_trial(session, code, m, rep, code == "P01" && m == 0 && rep == 1 ? 2 : 1,
                      storage::TrialStatus::done);
        }
    }
    tx.commit();
  }

  void store_trial(storage::Id session, const std::string& code, std::size_t m, int rep,
                   int attempt, storage::TrialStatus status) {
    storage::Trial t;
    t.session_id = session;
    t.movement = kMovements[m].id;
    t.repetition = rep;
    t.attempt = attempt;
    t.status = status;
    t.nominal_rate_hz = kRateHz;
    t.measured_rate_hz = kRateHz;
    t.frame_count = kFrames;
    const storage::Id id = storage::insert_trial(db, t);
    storage::SampleChunk c;
    for (int f = 0; f < kFrames; ++f) {
      c.frame_counter.push_back(static_cast<std::uint32_t>(f));
      c.device_time.push_back(1000.0 + f / kRateHz);  // the tracker's clock: not from 0
      c.host_time.push_back(5.0 + f / kRateHz);
      const auto q = sensor_frame_of(
          status == storage::TrialStatus::done ? angles_at(code, m, rep, f) : Dofs{}, f);
      c.quaternions.insert(c.quaternions.end(), q.begin(), q.end());
    }
    storage::append_samples(db, id, c);
  }

  JobInput input() { return job_input(db, sessions); }

  // run_job with the checks every type shares: progress reported, each value in [0, 1] and none
  // below the one before; the result names its type and its parameters with the schema's
  // defaults filled in (SPEC §10), its provenance, warnings, and its figures' names; each figure
  // drawn.
  JobOutput run_checked(const std::string& type, const json& params) {
    std::vector<double> progress;
    JobControl control;
    control.progress = [&](double f, const std::string&) { progress.push_back(f); };
    JobOutput out = run_job(type, params, input(), control);
    EXPECT_FALSE(progress.empty()) << type;
    for (std::size_t i = 0; i < progress.size(); ++i) {
      EXPECT_GE(progress[i], 0.0) << type << " report " << i;
      EXPECT_LE(progress[i], 1.0) << type << " report " << i;
      if (i > 0) {
        EXPECT_GE(progress[i], progress[i - 1]) << type << " report " << i;
      }
    }
    const json& r = out.result;
    EXPECT_EQ(r.at("job"), type);
    EXPECT_EQ(r.at("params"), job_params(type, params)) << type;
    EXPECT_TRUE(r.at("provenance").contains("threads")) << type;
    EXPECT_TRUE(r.at("provenance").contains("seeds")) << type;
    // The study has what every method assumes (movements, trials, frames): nothing to warn of.
    EXPECT_EQ(r.at("warnings"), json::array()) << type;
    json names = json::array();
    for (const auto& f : out.figures) {
      names.push_back(f.name);
      EXPECT_NE(figures::to_svg(f).find("<svg"), std::string::npos) << type << " " << f.name;
    }
    EXPECT_EQ(r.at("figures"), names) << type;
    return out;
  }
};

// What each job type is run with where any parameters do (cancellation, refusals): small, so the
// suite stays fast. A type added to job_types() without a row here fails
// EveryJobTypeHasItsTests; each row's type has its own TEST_F below.
inline json small_params(const std::string& type) {
  static const std::map<std::string, json> kSmall{
      {"autoencoder",
       {{"k", {1}}, {"epochs", 1}, {"architectures", {"linear"}}, {"representations", {"expmap"}}}},
      {"joint-angles", json::object()},
      {"joint-ranking", {{"trees", 5}}},
      {"pca", {{"groups", {"combined"}}}},
      {"report", {{"analyses", {{"joint-angles", json::object()}}}}},
      {"sensor-reduction", {{"input_joints", {"T_IP", "I_MCP"}}, {"epochs", 1}, {"hidden", 2}}},
      {"validation", {{"fixtures", {{{"movement", "J1"}, {"set_deg", {{"I_MCP_flexion", 30}}}}}}}}};
  const auto it = kSmall.find(type);
  return it == kSmall.end() ? json() : it->second;
}
const std::set<std::string> kTypesTested{"autoencoder", "joint-angles",     "joint-ranking", "pca",
                                         "report",      "sensor-reduction", "validation"};

}  // namespace handlab::api::jobs_test
