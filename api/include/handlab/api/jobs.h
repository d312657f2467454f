#pragma once
// Analysis jobs (SPEC §5, §10): one function per job type, the same code whether a job was
// started over REST, from the command line on a database, or on a CSV file. A job reads its
// trials, reports progress, stops when cancelled, and returns its result document.
#include <handlab/analysis/kinematics.h>
#include <handlab/api/figures/figure.h>
#include <handlab/api/io/recording_csv.h>
#include <handlab/storage/analysis.h>
#include <handlab/storage/study.h>

#include <algorithm>
#include <functional>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

namespace handlab::api {

// A trial with what its joint kinematics need.
struct JobTrial {
  io::TrialSamples samples;
  std::string kind = "other";  // the movement's kind: posture | grasp | other
  analysis::Boresight boresight = analysis::identity_boresight();
  analysis::Quat device_to_source = analysis::identity();
  double rate_hz = 100.0;
  std::int64_t trial_id = 0;  // stored trial, 0 for a file
};

// A job's output as stored: its result document and its figures' SVG by name.
struct PriorOutput {
  nlohmann::json result;
  std::vector<std::pair<std::string, std::string>> figures;
};

struct JobInput {
  std::vector<JobTrial> trials;
  std::string source;  // for messages and provenance, e.g. a file name or "session 3"
  // The stored output of an identical request on these samples (a pipeline's earlier step), if
  // any: what a report reads instead of running that job again. Empty: none is looked up.
  std::function<std::optional<PriorOutput>(const std::string& type, const nlohmann::json& params)>
      prior;
};

// Thrown out of a job that saw cancelled() become true.
struct JobCancelled : std::runtime_error {
  JobCancelled() : std::runtime_error("cancelled") {}
};

// The threads a job may use (both cores, at most 2; 1 when the machine has one): a job's result
// is the same bits whatever the count, which its provenance records.
int default_job_threads();

struct JobControl {
  std::function<void(double fraction, const std::string& message)> progress = [](double,
                                                                                 const auto&) {};
  int threads = default_job_threads();
  std::function<bool()> cancelled = [] { return false; };
  void check() const {
    if (cancelled()) throw JobCancelled();
  }
};

// A recording file's trials (movement kinds from the default protocol; one boresight).
JobInput job_input(const io::Recording& recording, const analysis::Boresight& boresight,
                   double rate_hz, const std::string& source);
// The accepted trials of stored sessions, each with its session's boresight, rotation C,
// protocol rate and movement kinds. Throws NotFound-like InputError for an unknown session.
JobInput job_input(storage::Database& db, const std::vector<std::int64_t>& sessions);

// The job types, for listings and validation: "pca", …
std::vector<std::string> job_types();

struct JobOutput {
  nlohmann::json result;  // {job, params (defaults filled in), figures, tables (names), …}
  std::vector<figures::Figure> figures;
  std::vector<std::pair<std::string, std::string>> tables;  // name → CSV text
  std::vector<storage::JobDocument> documents;              // e.g. report.html, report.pdf
};

// JobInput::prior over a database: the stored result (with its figures) of the same request
// on the same sessions and samples.
std::function<std::optional<PriorOutput>(const std::string&, const nlohmann::json&)> stored_outputs(
    storage::Database& db, const std::vector<storage::Id>& sessions,
    const std::string& samples_sha256);

// Runs a job on checked parameters (schemas/jobs/TYPE.schema.json; validate_job_params). The
// caller adds provenance. Throws InputError for input the job cannot use, JobCancelled.
JobOutput run_job(const std::string& type, const nlohmann::json& params, const JobInput& input,
                  const JobControl& control = {});

// Checks parameters against the type's schema; throws InputError (source "params") with the
// JSON pointer, or NotFound for an unknown type.
void validate_job_params(const std::string& type, const nlohmann::json& params);
// The type's parameters as its schema's defaults (each property's "default"; one source for the
// jobs and the documents), with `given` over them (top-level keys). NotFound for an unknown type.
nlohmann::json job_params(const std::string& type, const nlohmann::json& given);

// Identifies a request: SHA-256 of its type, parameters and inputs.
std::string job_request_key(const std::string& type, const nlohmann::json& params,
                            const nlohmann::json& inputs);

// Queues a job over the sessions' accepted trials (the caller holds a transaction) and audits it
// with `detail`; returns its id.
storage::Id queue_job(storage::Database& db, const std::string& type, const nlohmann::json& params,
                      const std::vector<storage::Id>& sessions, std::optional<double> time_limit_s,
                      const std::string& actor, const std::string& detail);

// Wakes the job workers (a job was queued or asked to stop), and tells of jobs that changed.
// Implemented by server/.
class JobScheduler {
 public:
  virtual ~JobScheduler() = default;
  virtual void notify() = 0;
  // A count of the job changes heard (a status, progress or message): this process's, and on
  // PostgreSQL every server's and worker's.
  virtual std::uint64_t changes_heard() = 0;
  // Returns once changes_heard() has passed `seen`, or after at most `timeout` (sooner when
  // other processes' changes cannot be heard: the caller then looks at the database again).
  virtual void wait_for_change(std::uint64_t seen, std::chrono::milliseconds timeout) = 0;
};

// Provenance of a result: inputs (trial ids or ids in the file), SHA-256 of their samples,
// HandLab version and build. Merged into the result's own (run_job: the threads and every seed
// of the parameters), beside the run's times, which only provenance holds.
nlohmann::json job_provenance(const JobInput& input);

// Joint quaternions (frames × 15, w ≥ 0) of every input trial, each filtered at filter_hz
// (SPEC §4) when given. Reports progress up to `share` of the job.
std::vector<analysis::Quats> job_joints(const JobInput& input, std::optional<double> filter_hz,
                                        const JobControl& control, double share);

// What the learned jobs learn from (SPEC §6): every frame of every input trial as the 45
// exponential maps of its (filtered) joint quaternions, v = log(q), joint-major; the frame's
// trial and movement; and whether the split holds it out.
struct LearningSet {
  analysis::RowMatrix x;           // frames × 45
  std::vector<std::size_t> trial;  // per frame: index into the input's trials
  std::vector<int> movement;       // per frame: index into `movements`
  std::vector<std::string> movements;
  std::vector<bool> test;  // per frame: held out
  nlohmann::json split;    // what was held out, for the result
  std::size_t test_rows() const {
    return static_cast<std::size_t>(std::count(test.begin(), test.end(), true));
  }
};
// split "trial": the last trial of each participant's movement is held out (a movement with one
// trial is kept for training); "random": a seeded frame-level share `test_fraction`.
LearningSet learning_set(const JobInput& input, const std::vector<analysis::Quats>& joints,
                         const std::string& split, double test_fraction, std::uint64_t seed);

// K-fold cross-validation: each frame's fold, 0..k−1. Frame-level ("random") splits are
// stratified by movement (each movement's frames shuffled, then dealt to the folds in turn);
// trial splits keep each recorded trial (participant, movement, repetition) in one fold, each
// movement's trials shuffled and dealt in turn. Throws InputError when a fold would be empty.
std::vector<int> cv_folds(const LearningSet& set, const std::string& split, int k,
                          std::uint64_t seed, const std::string& source);
// Mean and standard deviation (numpy's default, over the folds: ddof 0) of per-fold values.
nlohmann::json cv_summary(int k, const std::string& name, const std::vector<double>& per_fold);

}  // namespace handlab::api
