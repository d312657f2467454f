#pragma once
// Internal: what the job types share.
#include <handlab/api/jobs.h>

#include <algorithm>
#include <optional>
#include <string>
#include <vector>

namespace handlab::api::detail {

// Joint quaternions (frames × 15, w ≥ 0) of every input trial, each filtered at filter_hz
// (SPEC §4) when given. Reports progress up to `share` of the job.
std::vector<analysis::Quats> job_joints(const JobInput& input, std::optional<double> filter_hz,
                                        const JobControl& control, double share);

// The filter_hz parameter: null means unfiltered.
std::optional<double> filter_param(const nlohmann::json& params);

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

// The worker threads a learned job uses (both cores).
int learning_threads();

}  // namespace handlab::api::detail
