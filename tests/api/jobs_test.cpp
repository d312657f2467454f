// Every job type run without a server (issue 19): a small study stored through storage's
// functions (two participants, a protocol, sessions with both boresight stages, accepted trials
// and a rejected attempt), read back with job_input(db, sessions), each type run with run_job and
// its result held against what SPEC §5, §6 and §10 say of it. The expected numbers come from the
// postures the study was built from, by formulas written here (Eigen's AngleAxis rotations, the
// covariance of the flexion angles), never from HandLab's own output. Also: queue_job and
// stored_outputs, parameters outside a type's schema, cancellation, progress, an unknown type.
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

namespace handlab::api {
namespace jobs_test {
namespace {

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
std::size_t spec_dof_index(const std::string& name) {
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
Dofs jig_posture() {
  Dofs p{};
  p[0] = 25, p[1] = 12, p[2] = -18, p[3] = 20, p[4] = 15;  // thumb
  p[5] = 30, p[6] = -8, p[7] = 45, p[8] = 20;              // index
  p[9] = 10, p[10] = 5, p[13] = 35, p[14] = -6, p[17] = 50, p[18] = 9, p[20] = 12;
  return p;
}

// The target of a participant's movement (degrees, before the repetition's scale).
Dofs target_of(const std::string& participant, std::size_t movement) {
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
Dofs angles_at(const std::string& participant, std::size_t movement, int repetition, int frame) {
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
Eigen::Quaterniond joint_rotation(const SpecJoint& j, const Dofs& p) {
  const auto angle = [&](int dof) {
    return dof < 0 ? 0.0 : p[static_cast<std::size_t>(dof)] / kDegPerRad;
  };
  return Eigen::Quaterniond(Eigen::AngleAxisd(angle(j.rotation), Eigen::Vector3d::UnitX()) *
                            Eigen::AngleAxisd(angle(j.abduction), Eigen::Vector3d::UnitZ()) *
                            Eigen::AngleAxisd(angle(j.flexion), Eigen::Vector3d::UnitY()));
}

// Each sensor's fixed mounting on its segment: what the boresight takes out (SPEC §3).
Eigen::Quaterniond mount_of(int station) {
  const Eigen::Vector3d axis = Eigen::Vector3d(1.0, station % 3, 2.0 - station % 2).normalized();
  return Eigen::Quaterniond(Eigen::AngleAxisd(0.05 + 0.07 * station, axis));
}

// The 16 sensors' quaternions (w, x, y, z) of a posture, the hand palm down along +X (SPEC §1):
// segment ⊗ mount with each child segment = parent ⊗ its joint rotation; every fifth sample
// reported as −q, as trackers do.
std::array<double, 64> sensor_frame_of(const Dofs& p, int frame) {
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
double quantile_of_sorted(const std::vector<double>& v, double p) {
  const double pos = p * static_cast<double>(v.size() - 1);
  const auto i = static_cast<std::size_t>(std::floor(pos));
  if (i + 1 >= v.size()) return v.back();
  return v[i] + (pos - static_cast<double>(i)) * (v[i + 1] - v[i]);
}

std::set<std::string> names_of(const json& list) {
  const auto v = list.get<std::vector<std::string>>();
  return {v.begin(), v.end()};
}

// The kind of the output's figure `name`, by its JSON name ("" when there is no such figure).
std::string kind_of(const JobOutput& out, const std::string& name) {
  for (const auto& f : out.figures)
    if (f.name == name) return figures::to_json(f).at("kind");
  return "";
}

// The participants' movements: P01 all but the jig, P02 all.
std::vector<std::size_t> movements_of(const std::string& participant) {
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
json small_params(const std::string& type) {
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
TEST_F(JobStudy, AutoencodersAreScoredPerParticipantOnTheTrialSplit) {
  const JobOutput out = run_checked("autoencoder", {{"k", {1, 2}}, {"epochs", 2}});
  const json& r = out.result;
  std::set<std::tuple<std::string, std::string, std::string, int>> seen;
  for (const json& row : r.at("results")) {
    seen.insert({row.at("participant").get<std::string>(),
                 row.at("representation").get<std::string>(),
                 row.at("architecture").get<std::string>(), row.at("k").get<int>()});
    EXPECT_EQ(row.at("epochs"), 2);
    for (const char* score : {"train_rmse_deg", "test_rmse_deg"}) {
      EXPECT_TRUE(std::isfinite(row.at(score).get<double>())) << row.dump();
      EXPECT_GE(row.at(score).get<double>(), 0.0) << row.dump();
    }
  }
  EXPECT_EQ(seen.size(), 16u);  // 2 participants × 2 representations × 2 architectures × 2 k
  EXPECT_EQ(r.at("results").size(), 16u);
  for (const std::string who : {"P01", "P02"})
    for (const std::string rep : {"quaternion", "expmap"})
      for (const std::string arch : {"linear", "deep"})
        for (const int k : {1, 2}) EXPECT_TRUE(seen.count({who, rep, arch, k})) << who << rep;
  EXPECT_EQ(r.at("split").at("kind"), "trial");
  EXPECT_EQ(r.at("split").at("test_trials"), 11);  // every participant's movement has 2
  int p01 = 0;
  for (const json& row : r.at("pca")) {
    if (row.at("participant") != "P01" || row.at("k") != 2) continue;
    ++p01;
    EXPECT_LT(row.at("train_rmse_deg").get<double>(), 1e-6);
    EXPECT_LT(row.at("test_rmse_deg").get<double>(), 1e-6);
  }
  EXPECT_EQ(p01, 1);
  EXPECT_EQ(r.at("figures"), (json{"rmse_vs_k"}));
}

// SPEC §6, §10: importances normalised, a joint's the sum of its three features', the ranking
// in their order; the split and the cross-validation as recorded.
TEST_F(JobStudy, JointRankingRanksTheJointsByTheirImportance) {
  const JobOutput out = run_checked("joint-ranking", {{"trees", 10}, {"seed", 3}, {"cv", 2}});
  const json& r = out.result;
  const double accuracy = r.at("accuracy");
  // Half of each held-out frame holds one of six distinct postures (×1.1 of the trained one):
  // at least those are told apart, whatever the forest does with the frames near the flat start.
  EXPECT_GE(accuracy, 0.45);
  EXPECT_LE(accuracy, 1.0);
  const auto fi = r.at("feature_importance").get<std::vector<double>>();
  ASSERT_EQ(fi.size(), 45u);
  double sum = 0;
  for (double v : fi) {
    EXPECT_GE(v, 0.0);
    sum += v;
  }
  EXPECT_NEAR(sum, 1.0, 1e-9);
  const json& joints = r.at("joint_importance");
  ASSERT_EQ(joints.size(), 15u);
  double joint_sum = 0;
  for (int j = 0; j < 15; ++j) {
    const double v = joints.at(kSpecJoints[j].name);
    EXPECT_NEAR(v, fi[3 * j] + fi[3 * j + 1] + fi[3 * j + 2], 1e-12) << kSpecJoints[j].name;
    joint_sum += v;
  }
  EXPECT_NEAR(joint_sum, 1.0, 1e-9);
  const json& ranking = r.at("ranking");
  ASSERT_EQ(ranking.size(), 15u);
  EXPECT_EQ(names_of(ranking).size(), 15u);
  for (std::size_t i = 1; i < ranking.size(); ++i)
    EXPECT_GE(joints.at(ranking[i - 1].get<std::string>()).get<double>(),
              joints.at(ranking[i].get<std::string>()).get<double>());
  EXPECT_EQ(r.at("split").at("kind"), "trial");
  EXPECT_EQ(r.at("split").at("test_rows"), 11 * kFrames);
  EXPECT_EQ(r.at("split").at("train_rows"), 11 * kFrames);
  const json& cv = r.at("cv");
  EXPECT_EQ(cv.at("folds"), 2);
  const auto folds = cv.at("fold_accuracy").get<std::vector<double>>();
  ASSERT_EQ(folds.size(), 2u);
  for (double a : folds) EXPECT_TRUE(a >= 0 && a <= 1) << a;
  const double mean = (folds[0] + folds[1]) / 2;
  EXPECT_NEAR(cv.at("accuracy_mean").get<double>(), mean, 1e-12);
  EXPECT_NEAR(cv.at("accuracy_sd").get<double>(), std::abs(folds[0] - folds[1]) / 2, 1e-12);
  EXPECT_EQ(r.at("figures"), (json{"joint_importance"}));
  EXPECT_EQ(kind_of(out, "joint_importance"), "bar");
}

// SPEC §6, §10: the paper's six joints need the eight stations SPEC §6 lists; the other nine are
// predicted; the test RMSE is eq. 6 over the cells of rmse_by_movement_joint.
TEST_F(JobStudy, SensorReductionPredictsTheOtherJointsFromTheLayoutsStations) {
  const json six{"T_IP", "I_MCP", "I_PIP", "M_MCP", "L_MCP", "L_PIP"};
  const JobOutput out =
      run_checked("sensor-reduction", {{"input_joints", six}, {"hidden", 4}, {"epochs", 3}});
  const json& r = out.result;
  EXPECT_EQ(r.at("stations"), (json{1, 3, 4, 5, 6, 8, 14, 15}));
  const std::set<std::string> inputs = names_of(six),
                              predicted = names_of(r.at("predicted_joints"));
  EXPECT_EQ(names_of(r.at("input_joints")), inputs);
  ASSERT_EQ(predicted.size(), 9u);
  for (const auto& j : kSpecJoints)
    EXPECT_NE(predicted.count(j.name), inputs.count(j.name)) << j.name;
  const double test_rmse = r.at("test_rmse_deg"), train_rmse = r.at("train_rmse_deg");
  EXPECT_TRUE(std::isfinite(test_rmse) && test_rmse >= 0);
  EXPECT_TRUE(std::isfinite(train_rmse) && train_rmse >= 0);
  EXPECT_LE(r.at("vaf_percent").get<double>(), 100.0);
  EXPECT_EQ(r.at("vaf_per_column_percent").size(), 27u);
  ASSERT_EQ(r.at("combinations").size(), 1u);
  EXPECT_EQ(r.at("combinations")[0].at("input_joints"), r.at("input_joints"));
  // Eq. 6 per cell, then over every test row: movements A*, G* have 2 held-out trials (one per
  // participant), the jig one (P02's).
  const json& cells = r.at("rmse_by_movement_joint");
  ASSERT_EQ(cells.size(), std::size(kMovements));
  double squares = 0, rows = 0;
  for (const auto& m : kMovements) {
    const json& row = cells.at(m.id);
    ASSERT_EQ(row.size(), 9u) << m.id;
    const double n = std::string(m.id) == "J1" ? kFrames : 2 * kFrames;
    for (const auto& [joint, value] : row.items()) {
      EXPECT_TRUE(predicted.count(joint)) << joint;
      squares += n * value.get<double>() * value.get<double>();
    }
    rows += n;
  }
  EXPECT_NEAR(std::sqrt(squares / (rows * 9)), test_rmse, 1e-9 * (1 + test_rmse));
  const std::set<std::string> figures = names_of(r.at("figures"));
  for (const char* f :
       {"rmse_by_combination", "rmse_by_movement_joint", "rmse_by_movement_joint_train"})
    EXPECT_TRUE(figures.count(f)) << f;
  EXPECT_EQ(kind_of(out, "rmse_by_combination"), "bar");
  EXPECT_EQ(kind_of(out, "rmse_by_movement_joint"), "heatmap");
}

// The search of the schema's description: the top joints with each candidate in turn, then
// every joint whose two stations the chosen layout has already (I_PIP: I_MCP's and I_DIP's).
TEST_F(JobStudy, SensorReductionSearchesTheRankingAndAddsJointsTheLayoutMeasuresAlready) {
  const json ranking{"I_MCP", "I_DIP", "M_PIP", "T_IP",  "R_MCP", "L_MCP", "I_PIP", "M_MCP",
                     "R_PIP", "L_PIP", "T_CMC", "T_MCP", "M_DIP", "R_DIP", "L_DIP"};
  const JobOutput out = run_checked(
      "sensor-reduction",
      {{"ranking", ranking}, {"top_joints", 2}, {"candidates", 2}, {"hidden", 3}, {"epochs", 2}});
  const json& c = out.result.at("combinations");
  ASSERT_EQ(c.size(), 3u);
  EXPECT_EQ(c[0].at("input_joints"), (json{"I_MCP", "I_DIP", "M_PIP"}));
  EXPECT_EQ(c[1].at("input_joints"), (json{"I_MCP", "I_DIP", "T_IP"}));
  EXPECT_TRUE(c[2].value("shared", false));
  // The better of the two, then every joint within its stations (SPEC §1's parent and child).
  const json& best = c[1].at("test_rmse_deg") < c[0].at("test_rmse_deg") ? c[1] : c[0];
  std::set<std::string> expected = names_of(best.at("input_joints"));
  std::set<int> layout;
  for (const auto& j : kSpecJoints)
    if (expected.count(j.name)) layout.insert({j.parent, j.child});
  for (const auto& j : kSpecJoints)
    if (layout.count(j.parent) && layout.count(j.child)) expected.insert(j.name);
  EXPECT_TRUE(expected.count("I_PIP"));
  EXPECT_EQ(names_of(c[2].at("input_joints")), expected);
  EXPECT_EQ(out.result.at("input_joints"), c[2].at("input_joints"));
  EXPECT_EQ(out.result.at("stations"), json(std::vector<int>(layout.begin(), layout.end())));
}

// A report of three analyses: its two documents, Table 1 from the jig, the figures the analyses
// draw (Figs. 9–12) and not the others', and where each analysis came from.
TEST_F(JobStudy, AReportHoldsItsAnalysesDocumentsAndFigures) {
  const json analyses{
      {"joint-angles", {{"filter_hz", nullptr}}},
      {"validation",
       {{"fixtures", {{{"movement", "J1"}, {"set_deg", {{"T_CMC_rotation", -18}}}}}}}},
      {"pca", {{"groups", {"combined"}}, {"max_k", 3}, {"eigenpostures", 1}}}};
  const JobOutput out = run_checked("report", {{"title", "A small study"}, {"analyses", analyses}});
  const json& r = out.result;
  EXPECT_EQ(r.at("documents"), (json{"report.html", "report.pdf"}));
  ASSERT_EQ(out.documents.size(), 2u);
  EXPECT_EQ(out.documents[0].name, "report.html");
  const std::string& html = out.documents[0].content;
  EXPECT_NE(html.find("<h1>A small study</h1>"), std::string::npos);
  EXPECT_NE(html.find("2 participants, 6 movements, 22 trials, 2200 frames"), std::string::npos);
  EXPECT_NE(html.find("<td>T_CMC_rotation</td>"), std::string::npos);  // Table 1's rows
  EXPECT_EQ(out.documents[1].name, "report.pdf");
  EXPECT_EQ(out.documents[1].media_type, "application/pdf");
  EXPECT_EQ(out.documents[1].content.substr(0, 5), "%PDF-");
  std::set<int> drawn;
  for (const json& f : r.at("figures_drawn")) drawn.insert(f.at("figure").get<int>());
  EXPECT_EQ(drawn, (std::set<int>{9, 10, 11, 12}));
  ASSERT_EQ(r.at("analyses").size(), 3u);
  for (const json& a : r.at("analyses")) EXPECT_EQ(a.at("source"), "run by the report") << a;
  EXPECT_EQ(r.at("warnings"), json::array());
  EXPECT_GE(r.at("pages").get<int>(), 9);  // the text, then a page per panel: Fig. 9's five, 10-12

  // An analysis's parameters outside its schema: refused where they are in the report's.
  try {
    run_job("report", {{"analyses", {{"pca", {{"max_k", 0}}}}}}, input());
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_EQ(e.field(), "/analyses/pca/max_k");
  }
}

// queue_job stores the request as a worker reads it; once run, its stored result (with its
// figures) answers the identical request on the same samples through stored_outputs, which a
// report reads instead of running the analysis again.
TEST_F(JobStudy, AQueuedJobsStoredResultAnswersAReportsAnalysis) {
  const json pca{{"groups", {"combined"}}, {"max_k", 3}, {"eigenpostures", 1}};
  const json inputs{{"sessions", sessions}};
  storage::Id id = 0;
  {
    storage::Transaction tx(db);
    id = queue_job(db, "pca", pca, sessions, 60.0, "analyst", "from the test");
    tx.commit();
  }
  const auto queued = storage::find_job(db, id);
  ASSERT_TRUE(queued);
  EXPECT_EQ(queued->type, "pca");
  EXPECT_EQ(queued->status, storage::JobStatus::queued);
  EXPECT_EQ(json::parse(queued->params), pca);
  EXPECT_EQ(json::parse(queued->inputs), inputs);
  EXPECT_EQ(queued->request_key, job_request_key("pca", pca, inputs));
  EXPECT_EQ(queued->time_limit_s, 60.0);
  EXPECT_EQ(queued->created_by, "analyst");
  const auto audit = storage::list_audit(db, {});
  EXPECT_TRUE(std::any_of(audit.begin(), audit.end(), [&](const storage::AuditEntry& a) {
    return a.action == "create" && a.entity == "job" && a.entity_id == id &&
           a.detail == "from the test";
  }));
  EXPECT_NE(job_request_key("pca", json{{"max_k", 4}}, inputs), queued->request_key);

  // A worker's run (as server/jobs does it), stored with its figures; its scree replaced by a
  // marked drawing, to tell a stored figure from one drawn again.
  auto claimed = storage::claim_job(db);
  ASSERT_TRUE(claimed);
  ASSERT_EQ(claimed->id, id);
  const JobInput in = input();
  const std::string hash = job_provenance(in).at("samples_sha256");
  const JobOutput out = run_job("pca", json::parse(claimed->params), in);
  claimed->status = storage::JobStatus::succeeded;
  claimed->result = out.result.dump();
  claimed->samples_sha256 = hash;
  const std::string marked =
      "<svg xmlns=\"http://www.w3.org/2000/svg\" data-stored=\"yes\" width=\"10\" "
      "height=\"10\"></svg>";
  {
    storage::Transaction tx(db);
    ASSERT_TRUE(storage::finish_job(db, *claimed));
    for (const auto& f : out.figures)
      storage::put_job_figure(db, id, f.name, f.name == "scree" ? marked : figures::to_svg(f),
                              figures::to_json(f).dump());
    tx.commit();
  }
  const auto prior = stored_outputs(db, sessions, hash);
  const auto found = prior("pca", pca);
  ASSERT_TRUE(found);
  EXPECT_EQ(found->result, out.result);
  EXPECT_EQ(found->figures.size(), out.figures.size());
  EXPECT_FALSE(prior("pca", json{{"max_k", 4}}));  // another request
  EXPECT_FALSE(prior("joint-angles", pca));
  EXPECT_FALSE(stored_outputs(db, sessions, std::string(64, '0'))("pca", pca));  // other samples
  EXPECT_FALSE(stored_outputs(db, {sessions[0]}, hash)("pca", pca));             // other inputs

  JobInput with_prior = in;
  with_prior.prior = prior;
  const JobOutput report = run_job("report", {{"analyses", {{"pca", pca}}}}, with_prior);
  ASSERT_EQ(report.result.at("analyses").size(), 1u);
  EXPECT_EQ(report.result.at("analyses")[0].at("source"), "stored result");
  EXPECT_NE(report.documents.at(0).content.find("data-stored=\"yes\""), std::string::npos);
  const JobOutput again = run_job("report", {{"analyses", {{"pca", pca}}}}, in);  // no prior
  EXPECT_EQ(again.result.at("analyses")[0].at("source"), "run by the report");
  EXPECT_EQ(again.documents.at(0).content.find("data-stored"), std::string::npos);
}

// SPEC §10 and the schemas: for every type, a value outside its schema is refused before any
// work, naming its JSON pointer; so is a key the schema does not have.
TEST_F(JobStudy, ParametersOutsideTheSchemaAreRefusedNamingThePointer) {
  const JobInput in = input();
  for (const std::string& type : job_types()) {
    json bad = small_params(type);
    std::string pointer = "/filter_hz";
    if (type == "report")
      bad["title"] = std::string(201, 'x'), pointer = "/title";
    else
      bad["filter_hz"] = -1;
    try {
      run_job(type, bad, in);
      ADD_FAILURE() << type << ": no error";
    } catch (const InputError& e) {
      EXPECT_EQ(e.field(), pointer) << type << ": " << e.what();
      EXPECT_EQ(e.source(), "params") << type;
    }
    EXPECT_THROW(validate_job_params(type, bad), InputError) << type;
    json unknown = small_params(type);
    unknown["tempo"] = 1;
    try {
      run_job(type, unknown, in);
      ADD_FAILURE() << type << ": no error";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find("tempo"), std::string::npos) << type << ": " << e.what();
    }
    EXPECT_NO_THROW(validate_job_params(type, small_params(type))) << type;
  }
}

// Every type stops when asked: cancelled from the start, or once it has reported progress.
TEST_F(JobStudy, EveryTypeStopsWithJobCancelledWhenCancelled) {
  const JobInput in = input();
  for (const std::string& type : job_types()) {
    JobControl now;
    now.cancelled = [] { return true; };
    EXPECT_THROW(run_job(type, small_params(type), in, now), JobCancelled) << type;
    bool reported = false;
    JobControl later;
    later.progress = [&](double, const std::string&) { reported = true; };
    later.cancelled = [&] { return reported; };
    EXPECT_THROW(run_job(type, small_params(type), in, later), JobCancelled) << type;
    EXPECT_TRUE(reported) << type;
  }
}

TEST_F(JobStudy, AnUnknownTypeIsNotFoundAndNoTrialsIsBadInput) {
  EXPECT_THROW(run_job("magic", json::object(), input()), NotFound);
  EXPECT_THROW(validate_job_params("magic", json::object()), NotFound);
  EXPECT_THROW(job_params("magic", json::object()), NotFound);
  JobInput none;
  none.source = "nothing";
  EXPECT_THROW(run_job("joint-angles", json::object(), none), InputError);
}

}  // namespace
}  // namespace jobs_test
}  // namespace handlab::api
