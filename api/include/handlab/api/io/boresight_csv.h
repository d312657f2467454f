#pragma once
#include <handlab/analysis/kinematics.h>

#include <istream>
#include <string>

namespace handlab::api::io {

// A boresight file: header `station,qw,qx,qy,qz`, then exactly one row per station 1..16 in any
// order, each quaternion unit within 1e-3 (renormalised). Throws InputError with line and field.
analysis::Boresight read_boresight_csv(std::istream& in, const std::string& source);

}  // namespace handlab::api::io
