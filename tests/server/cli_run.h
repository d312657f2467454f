#pragma once
// The `handlab` executable run as a user runs it, for the tests of the command line.
#include <sys/wait.h>

#include <cstdlib>
#include <nlohmann/json.hpp>
#include <string>

#include "test_data.h"

namespace handlab::server {

struct CliRun {
  int code;
  std::string out, err;
};

inline std::string quote(const std::string& s) {
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

// `shell` runs before the command in the same shell (e.g. a ulimit).
inline CliRun handlab(const std::string& args, const std::string& shell = "") {
  test::TempDir io;
  const std::string cmd = shell + quote(HANDLAB_BINARY) + " " + args + " >" +
                          quote((io / "out").string()) + " 2>" + quote((io / "err").string()) +
                          " </dev/null";
  const int status = std::system(cmd.c_str());
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, test::read_file(io / "out"),
          test::read_file(io / "err")};
}

// A job run on the shared reference study (tests/data/reference-2p).
inline CliRun reference_job(const std::string& type, const nlohmann::json& params,
                            const std::string& more) {
  return handlab("job run " + type + " --csv " +
                 quote(test::data_path("reference-2p/reference-2p.wide.csv.gz").string()) +
                 (params.empty() ? "" : " --params " + quote(params.dump())) + " " + more);
}

}  // namespace handlab::server
