#pragma once
// Internal: what the job types share.
#include <handlab/api/jobs.h>

#include <optional>

namespace handlab::api::detail {

// The filter_hz parameter: null means unfiltered.
std::optional<double> filter_param(const nlohmann::json& params);

}  // namespace handlab::api::detail
