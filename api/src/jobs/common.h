#pragma once
// Internal: what the job types share.
#include <handlab/api/jobs.h>

#include <optional>
#include <vector>

namespace handlab::api::detail {

// Joint quaternions (frames × 15, w ≥ 0) of every input trial, each filtered at filter_hz
// (SPEC §4) when given. Reports progress up to `share` of the job.
std::vector<analysis::Quats> job_joints(const JobInput& input, std::optional<double> filter_hz,
                                        const JobControl& control, double share);

// The filter_hz parameter: null means unfiltered.
std::optional<double> filter_param(const nlohmann::json& params);

}  // namespace handlab::api::detail
