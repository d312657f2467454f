#include <handlab/api/version.h>
#include <handlab/server/cli.h>
#include <handlab/server/commands.h>

#include <algorithm>
#include <charconv>
#include <cstring>

namespace handlab::server {

std::string Args::get(const std::string& name, const std::string& fallback) const {
  const auto it = options.find(name);
  return it == options.end() ? fallback : it->second;
}

namespace {

// The option's value parsed whole as T, or the fallback when the option is absent.
template <class T>
T parsed(const Args& a, const std::string& name, T fallback, const char* what) {
  const auto it = a.options.find(name);
  if (it == a.options.end()) return fallback;
  T v{};
  const auto& s = it->second;
  const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (ec != std::errc() || end != s.data() + s.size())
    throw UsageError(name + " needs " + what + ", got '" + s + "'");
  return v;
}

}  // namespace

double Args::number(const std::string& name, double fallback) const {
  return parsed(*this, name, fallback, "a number");
}

int Args::integer(const std::string& name, int fallback) const {
  return parsed(*this, name, fallback, "an integer");
}

Args parse_args(std::span<char* const> argv, const std::vector<std::string>& valued,
                const std::vector<std::string>& flags,
                const std::map<std::string, std::string>& aliases) {
  const auto known = [](const std::vector<std::string>& v, const std::string& s) {
    return std::find(v.begin(), v.end(), s) != v.end();
  };
  Args a;
  for (std::size_t i = 0; i < argv.size(); ++i) {
    std::string arg = argv[i];
    if (arg.size() < 2 || arg[0] != '-') {
      a.positional.push_back(arg);
      continue;
    }
    std::string value;
    bool inline_value = false;
    if (const auto eq = arg.find('='); arg.rfind("--", 0) == 0 && eq != std::string::npos) {
      value = arg.substr(eq + 1);
      arg = arg.substr(0, eq);
      inline_value = true;
    }
    if (const auto alias = aliases.find(arg); alias != aliases.end()) arg = alias->second;
    if (known(flags, arg) && !inline_value) {
      a.options[arg] = "";
    } else if (known(valued, arg)) {
      if (!inline_value) {
        if (i + 1 >= argv.size()) throw UsageError(arg + " needs a value");
        value = argv[++i];
      }
      a.options[arg] = value;
    } else {
      throw UsageError("unknown option " + arg);
    }
  }
  return a;
}

namespace {

void print_overview(std::ostream& out) {
  out << "usage: handlab COMMAND [options]   (handlab COMMAND --help for its options)\n\n"
         "HandLab: experiment orchestration and analysis for electromagnetic hand-kinematics "
         "tracking.\n\ncommands:\n";
  for (const Command& c : commands()) {
    out << "  " << c.name << std::string(10 - std::min<std::size_t>(9, std::strlen(c.name)), ' ')
        << c.summary << '\n';
  }
}

}  // namespace

int run_cli(int argc, char** argv, std::ostream& out, std::ostream& err) {
  if (argc < 2) {
    print_overview(err);
    return kExitBadInput;
  }
  const std::string name = argv[1];
  if (name == "--help" || name == "-h" || name == "help") {
    print_overview(out);
    return kExitOk;
  }
  if (name == "--version") {
    out << api::version_string() << '\n';
    return kExitOk;
  }
  for (const Command& c : commands()) {
    if (name != c.name) continue;
    const std::span<char* const> rest(argv + 2, static_cast<std::size_t>(argc - 2));
    if (std::any_of(rest.begin(), rest.end(), [](const char* a) {
          return std::strcmp(a, "--help") == 0 || std::strcmp(a, "-h") == 0;
        })) {
      out << c.usage;
      return kExitOk;
    }
    try {
      return c.run(rest, out, err);
    } catch (const UsageError& e) {
      err << "handlab " << c.name << ": " << e.what() << "\n(handlab " << c.name
          << " --help for usage)\n";
      return kExitBadInput;
    } catch (const std::exception& e) {
      err << "handlab " << c.name << ": " << e.what() << '\n';
      return kExitFailure;
    }
  }
  err << "handlab: unknown command '" << name << "'\n\n";
  print_overview(err);
  return kExitBadInput;
}

}  // namespace handlab::server
