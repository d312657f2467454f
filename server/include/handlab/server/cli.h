#pragma once
// The command line: `handlab COMMAND [options]`. Exit codes: 0 success, 1 failure at run time
// (I/O, storage), 2 bad usage or bad input (the message says what and where).
#include <map>
#include <ostream>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

namespace handlab::server {

inline constexpr int kExitOk = 0;
inline constexpr int kExitFailure = 1;
inline constexpr int kExitBadInput = 2;

// A usage error: unknown option, missing value, wrong type.
class UsageError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Parsed arguments of one command: --name value / --flag options and positional arguments.
struct Args {
  std::map<std::string, std::string> options;  // "--port" → "8080"; flags map to ""
  std::vector<std::string> positional;
  bool has(const std::string& name) const { return options.count(name) > 0; }
  std::string get(const std::string& name, const std::string& fallback) const;
  double number(const std::string& name, double fallback) const;
  int integer(const std::string& name, int fallback) const;
};

// Parses argv against the options a command knows: `valued` take a value, `flags` do not.
// Short aliases (e.g. -o) are given as keys of `aliases`. Throws UsageError.
Args parse_args(std::span<char* const> argv, const std::vector<std::string>& valued,
                const std::vector<std::string>& flags,
                const std::map<std::string, std::string>& aliases = {});

// Runs `handlab` with argv (argv[0] is the program name).
int run_cli(int argc, char** argv, std::ostream& out, std::ostream& err);

}  // namespace handlab::server
