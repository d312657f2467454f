#pragma once
#include <nlohmann/json.hpp>
#include <string>

namespace handlab::api {

// The build id stamped into the binary: version, git commit, build type, compiler.
std::string version_string();
// GET /api/v1/version: {name, version, commit, build_type, compiler, schema_version}.
nlohmann::json version_json(int schema_version);
// GET /healthz: {status: "ok" | "degraded", database: bool}.
nlohmann::json health_json(bool database_ok);

}  // namespace handlab::api
