#include <handlab/api/errors.h>
#include <handlab/api/export.h>
#include <handlab/api/jobs.h>
#include <handlab/api/joints.h>
#include <handlab/api/protocols.h>
#include <handlab/api/schema.h>
#include <handlab/api/version.h>
#include <handlab/storage/access.h>
#include <handlab/storage/analysis.h>
#include <openssl/evp.h>

#include <algorithm>
#include <limits>
#include <map>
#include <memory>
#include <set>
#include <stdexcept>
#include <thread>

#include "common.h"

namespace handlab::api {

JobOutput run_pca_job(const nlohmann::json& params, const JobInput& input,
                      const JobControl& control);  // jobs/pca.cpp
JobOutput run_joint_angles_job(const nlohmann::json& params, const JobInput& input,
                               const JobControl& control);  // jobs/joint_angles.cpp
JobOutput run_validation_job(const nlohmann::json& params, const JobInput& input,
                             const JobControl& control);  // jobs/validation.cpp
JobOutput run_joint_ranking_job(const nlohmann::json& params, const JobInput& input,
                                const JobControl& control);  // jobs/joint_ranking.cpp
JobOutput run_autoencoder_job(const nlohmann::json& params, const JobInput& input,
                              const JobControl& control);  // jobs/autoencoder.cpp
JobOutput run_sensor_reduction_job(const nlohmann::json& params, const JobInput& input,
                                   const JobControl& control);  // jobs/sensor_reduction.cpp
JobOutput run_report_job(const nlohmann::json& params, const JobInput& input,
                         const JobControl& control);  // jobs/report.cpp

namespace {

// What a method assumes of its input. Less is still run, with a warning in the result: its
// numbers are then shaky, not wrong.
struct Assumes {
  std::size_t movements = 0;  // distinct movements
  std::size_t trials = 0;     // trials of every movement (per participant)
  std::size_t frames = 0;     // in all
  const char* why = "";
};

struct JobType {
  const char* name;
  JobOutput (*run)(const nlohmann::json&, const JobInput&, const JobControl&);
  Assumes assumes;
};
constexpr Assumes kNetworkAssumes{
    5, 1, 2000, "a network learns the hand's synergies from many movements' frames"};
constexpr JobType kJobTypes[] = {
    {"autoencoder", run_autoencoder_job, kNetworkAssumes},
    {"joint-angles", run_joint_angles_job, {}},
    {"joint-ranking",
     run_joint_ranking_job,
     {2, 2, 0,
      "a forest ranks joints by how they tell movements apart, tested on trials it did not "
      "see"}},
    {"pca",
     run_pca_job,
     {2, 1, 450,
      "PCA of 45 exponential-map features wants ten frames or more per feature, from several "
      "movements"}},
    {"report", run_report_job, {}},
    {"sensor-reduction", run_sensor_reduction_job, kNetworkAssumes},
    {"validation", run_validation_job, {}}};

// Where the input is thinner than the method assumes, one line each.
std::vector<std::string> thin_input(const Assumes& a, const JobInput& input) {
  std::map<std::string, std::size_t> trials;  // per participant and movement
  std::set<std::string> movements;
  std::size_t frames = 0;
  for (const JobTrial& t : input.trials) {
    ++trials[t.samples.id.participant + " " + t.samples.id.movement];
    movements.insert(t.samples.id.movement);
    frames += static_cast<std::size_t>(t.samples.t.size());
  }
  std::vector<std::string> out;
  const auto said = [&](std::size_t have, std::size_t want, const std::string& what) {
    if (have < want)
      out.push_back(what + std::to_string(have) + " where " + std::to_string(want) +
                    " or more are assumed: " + a.why);
  };
  said(movements.size(), a.movements, "movements: ");
  std::size_t fewest = std::numeric_limits<std::size_t>::max();
  for (const auto& [key, n] : trials) fewest = std::min(fewest, n);
  said(fewest, a.trials, "trials of a participant's movement, at the fewest: ");
  said(frames, a.frames, "frames: ");
  return out;
}

const JobType& job_type(const std::string& type) {
  for (const auto& t : kJobTypes)
    if (type == t.name) return t;
  throw NotFound("unknown job type '" + type + "' (GET /api/v1/job-types)");
}

}  // namespace

namespace {

std::map<std::string, std::string> movement_kinds(const ProtocolSpec& spec) {
  std::map<std::string, std::string> kinds;
  for (const auto& m : spec.movements) kinds[m.id] = m.kind;
  return kinds;
}

std::string kind_of(const std::map<std::string, std::string>& kinds, const std::string& m) {
  const auto it = kinds.find(m);
  return it == kinds.end() ? "other" : it->second;
}

}  // namespace

JobInput job_input(const io::Recording& recording, const analysis::Boresight& boresight,
                   double rate_hz, const std::string& source) {
  const auto kinds = movement_kinds(
      parse_protocol(nlohmann::json::parse(*embedded_file("shenoy2022.json")), kDefaultProtocol));
  JobInput in;
  in.source = source;
  for (const auto& t : recording.trials) {
    JobTrial j;
    j.samples = t;
    j.kind = kind_of(kinds, t.id.movement);
    j.boresight = boresight;
    j.rate_hz = rate_hz;
    in.trials.push_back(std::move(j));
  }
  return in;
}

JobInput job_input(storage::Database& db, const std::vector<std::int64_t>& sessions) {
  JobInput in;
  for (const storage::Id id : sessions) {
    const auto session = storage::find_session(db, id);
    if (!session) throw InputError("sessions", 0, "", "no session " + std::to_string(id));
    const auto protocol = storage::find_protocol(db, session->protocol_id);
    const ProtocolSpec spec =
        parse_protocol(nlohmann::json::parse(protocol->document), protocol->name);
    const auto kinds = movement_kinds(spec);
    const std::string code = storage::find_participant(db, session->participant_id)->code;
    const auto boresight = session_boresight(db, id).value_or(analysis::identity_boresight());
    const auto& c = session->device_to_source;
    for (const auto& t : accepted_trials(db, id)) {
      const storage::SampleChunk chunk = storage::read_samples(db, t.id);
      JobTrial j;
      j.samples.id = {code, t.movement, t.repetition};
      j.samples.t = chunk.trial_time();  // a recording starts on the tracker's clock
      j.samples.raw = Eigen::Map<const analysis::Quats>(
          chunk.quaternions.data(), static_cast<Eigen::Index>(chunk.frames()) * 16, 4);
      j.kind = kind_of(kinds, t.movement);
      j.boresight = boresight;
      j.device_to_source = analysis::Quat(c[0], c[1], c[2], c[3]).normalized();
      j.rate_hz = t.nominal_rate_hz.value_or(spec.rate_hz);
      j.trial_id = t.id;
      in.trials.push_back(std::move(j));
    }
    in.source += (in.source.empty() ? "session " : ", ") + std::to_string(id);
  }
  return in;
}

namespace detail {

std::optional<double> filter_param(const nlohmann::json& params) {
  const auto it = params.find("filter_hz");
  return it == params.end() || it->is_null() ? std::nullopt : std::optional(it->get<double>());
}

}  // namespace detail

std::vector<analysis::Quats> job_joints(const JobInput& input, std::optional<double> filter_hz,
                                        const JobControl& control, double share) {
  std::vector<analysis::Quats> joints(input.trials.size());
  for (std::size_t i = 0; i < input.trials.size(); ++i) {
    control.check();
    const JobTrial& t = input.trials[i];
    std::optional<analysis::Iir> filter;
    if (filter_hz) {
      io::Recording one;
      one.trials.push_back(t.samples);
      JointsOptions o;
      o.filter_hz = filter_hz;
      o.rate_hz = t.rate_hz;
      filter = joints_filter(one, o, input.source);
    }
    joints[i] = trial_joints(t.samples, t.boresight, filter, t.device_to_source).q;
    control.progress(share * static_cast<double>(i + 1) / static_cast<double>(joints.size()),
                     "joint angles of " + io::describe(t.samples.id));
  }
  return joints;
}

std::vector<std::string> job_types() {
  std::vector<std::string> out;
  for (const auto& t : kJobTypes) out.emplace_back(t.name);
  return out;
}

void validate_job_params(const std::string& type, const nlohmann::json& params) {
  job_type(type);
  validate_or_throw("jobs." + type + ".schema.json", params, "params");
}

nlohmann::json job_params(const std::string& type, const nlohmann::json& given) {
  job_type(type);
  // Read once per type: the schemas are built in.
  static const std::map<std::string, nlohmann::json> defaults = [] {
    std::map<std::string, nlohmann::json> out;
    for (const auto& t : kJobTypes) {
      const nlohmann::json schema =
          nlohmann::json::parse(*schema_text("jobs." + std::string(t.name) + ".schema.json"));
      nlohmann::json d = nlohmann::json::object();
      for (const auto& [key, property] : schema.at("properties").items())
        if (property.contains("default")) d[key] = property.at("default");
      out.emplace(t.name, std::move(d));
    }
    return out;
  }();
  nlohmann::json params = defaults.at(type);
  if (!given.is_null()) params.update(given);  // null: none given
  return params;
}

namespace {

// Every seed of a job's parameters, by JSON pointer.
void collect_seeds(const nlohmann::json& j, const std::string& at, nlohmann::json& seeds) {
  if (!j.is_object()) return;
  for (const auto& [key, value] : j.items()) {
    if (key == "seed")
      seeds[at + "/" + key] = value;
    else
      collect_seeds(value, at + "/" + key, seeds);
  }
}

}  // namespace

JobOutput run_job(const std::string& type, const nlohmann::json& params, const JobInput& input,
                  const JobControl& control) {
  const JobType& t = job_type(type);
  validate_job_params(type, params);
  if (input.trials.empty()) throw InputError(input.source, 0, "", "the job has no trials");
  JobOutput out = t.run(params, input, control);
  nlohmann::json seeds = nlohmann::json::object();
  collect_seeds(out.result.value("params", params), "/params", seeds);
  out.result["provenance"] = {{"threads", control.threads}, {"seeds", std::move(seeds)}};
  nlohmann::json warnings = out.result.value("warnings", nlohmann::json::array());
  for (auto& w : thin_input(t.assumes, input)) warnings.push_back(std::move(w));
  out.result["warnings"] = std::move(warnings);
  out.result["figures"] = nlohmann::json::array();
  for (const auto& f : out.figures) out.result["figures"].push_back(f.name);
  out.result["tables"] = nlohmann::json::array();
  for (const auto& [name, csv] : out.tables) out.result["tables"].push_back(name);
  return out;
}

namespace {

// Incremental SHA-256 as lower-case hex.
class Sha256 {
 public:
  Sha256() : ctx_(EVP_MD_CTX_new(), EVP_MD_CTX_free) {
    EVP_DigestInit_ex(ctx_.get(), EVP_sha256(), nullptr);
  }
  void update(const void* data, std::size_t n) { EVP_DigestUpdate(ctx_.get(), data, n); }
  void update(const std::string& s) { update(s.data(), s.size() + 1); }  // with its NUL
  std::string hex() {
    unsigned char digest[EVP_MAX_MD_SIZE];
    unsigned int n = 0;
    EVP_DigestFinal_ex(ctx_.get(), digest, &n);
    static constexpr char kHex[] = "0123456789abcdef";
    std::string out;
    for (unsigned int i = 0; i < n; ++i) {
      out += kHex[digest[i] >> 4];
      out += kHex[digest[i] & 15];
    }
    return out;
  }

 private:
  std::unique_ptr<EVP_MD_CTX, void (*)(EVP_MD_CTX*)> ctx_;
};

}  // namespace

std::string job_request_key(const std::string& type, const nlohmann::json& params,
                            const nlohmann::json& inputs) {
  Sha256 h;
  h.update(type);
  h.update(params.dump());  // nlohmann sorts object keys: equal documents, equal text
  h.update(inputs.dump());
  return h.hex();
}

storage::Id queue_job(storage::Database& db, const std::string& type, const nlohmann::json& params,
                      const std::vector<storage::Id>& sessions, std::optional<double> time_limit_s,
                      const std::string& actor, const std::string& detail) {
  storage::Job j;
  j.type = type;
  j.params = params.dump();
  const nlohmann::json inputs{{"sessions", sessions}};
  j.inputs = inputs.dump();
  j.request_key = job_request_key(type, params, inputs);
  j.time_limit_s = time_limit_s;
  j.created_by = actor;
  const storage::Id id = storage::insert_job(db, j);
  storage::audit(db, actor, "create", "job", id, detail);
  return id;
}

std::function<std::optional<PriorOutput>(const std::string&, const nlohmann::json&)> stored_outputs(
    storage::Database& db, const std::vector<storage::Id>& sessions,
    const std::string& samples_sha256) {
  return [&db, inputs = nlohmann::json{{"sessions", sessions}}, samples_sha256](
             const std::string& type, const nlohmann::json& params) -> std::optional<PriorOutput> {
    const auto job =
        storage::find_result(db, job_request_key(type, params, inputs), samples_sha256);
    if (!job || !job->result) return std::nullopt;
    PriorOutput out{nlohmann::json::parse(*job->result), {}};
    for (const auto& name : storage::job_figure_names(db, job->id))
      out.figures.emplace_back(name, storage::find_job_figure(db, job->id, name)->svg);
    return out;
  };
}

int default_job_threads() {
  return static_cast<int>(std::clamp(std::thread::hardware_concurrency(), 1u, 2u));
}

nlohmann::json job_provenance(const JobInput& input) {
  Sha256 h;
  nlohmann::json trials = nlohmann::json::array();
  for (const auto& t : input.trials) {
    h.update(t.samples.id.participant + "/" + t.samples.id.movement + "/" +
             std::to_string(t.samples.id.trial));
    h.update(t.samples.raw.data(), static_cast<std::size_t>(t.samples.raw.size()) * sizeof(double));
    h.update(t.boresight.data(), sizeof t.boresight);
    h.update(t.device_to_source.data(), sizeof(double) * 4);
    nlohmann::json j{{"participant", t.samples.id.participant},
                     {"movement", t.samples.id.movement},
                     {"trial", t.samples.id.trial},
                     {"frames", t.samples.frames()}};
    if (t.trial_id != 0) j["trial_id"] = t.trial_id;
    trials.push_back(std::move(j));
  }
  return {{"source", input.source},
          {"inputs", std::move(trials)},
          {"samples_sha256", h.hex()},
          {"version", version_string()}};
}

}  // namespace handlab::api
