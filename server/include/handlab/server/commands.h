#pragma once
// One function per subcommand; each takes its own arguments (after the command name).
#include <handlab/server/cli.h>

#include <ostream>
#include <span>

namespace handlab::server {

struct Command {
  const char* name;
  const char* summary;
  const char* usage;  // full --help text
  int (*run)(std::span<char* const> args, std::ostream& out, std::ostream& err);
};

std::span<const Command> commands();

}  // namespace handlab::server
