#include <handlab/api/version.h>

#include "build_info.h"

namespace handlab::api {

std::string version_string() {
  return std::string("handlab ") + HANDLAB_VERSION + " (" + HANDLAB_GIT_COMMIT + ", " +
         HANDLAB_BUILD_TYPE + ", " + HANDLAB_COMPILER + ")";
}

nlohmann::json version_json(int schema_version) {
  return {{"name", "handlab"},
          {"version", HANDLAB_VERSION},
          {"commit", HANDLAB_GIT_COMMIT},
          {"build_type", HANDLAB_BUILD_TYPE},
          {"compiler", HANDLAB_COMPILER},
          {"schema_version", schema_version}};
}

nlohmann::json health_json(bool database_ok) {
  return {{"status", database_ok ? "ok" : "degraded"}, {"database", database_ok}};
}

}  // namespace handlab::api
