// `handlab emulate`: the Liberty emulator on a pseudo-terminal, paced by the steady clock.
#include <handlab/server/acquisition/emulator_port.h>

#include <csignal>
#include <stdexcept>

#include "../command_impl.h"

namespace handlab::server::detail {
namespace {

liberty::EmulatorPort* g_port = nullptr;
void on_signal(int) {
  if (g_port) g_port->stop();
}

// "drop=0.01,corrupt=0.001,error=0.001,missing=5@2,stall=1@3,disconnect=10"
liberty::Faults parse_faults(const std::string& spec) {
  liberty::Faults f;
  std::size_t start = 0;
  while (start < spec.size()) {
    const std::size_t comma = spec.find(',', start);
    const std::string item =
        spec.substr(start, comma == std::string::npos ? spec.npos : comma - start);
    start = comma == std::string::npos ? spec.size() : comma + 1;
    const auto eq = item.find('=');
    if (eq == std::string::npos)
      throw UsageError("--faults: expected NAME=VALUE, got '" + item + "'");
    const std::string name = item.substr(0, eq), value = item.substr(eq + 1);
    const auto at = value.find('@');
    try {
      const double a = std::stod(value.substr(0, at));
      const double b = at == std::string::npos ? 0.0 : std::stod(value.substr(at + 1));
      if (name == "drop")
        f.drop_probability = a;
      else if (name == "corrupt")
        f.corrupt_probability = a;
      else if (name == "error")
        f.error_probability = a;
      else if (name == "flip")
        continue;  // sign flips are part of the motion settings (see --flip)
      else if (name == "missing")
        f.missing_station = static_cast<int>(a), f.missing_after_s = b;
      else if (name == "stall")
        f.stall_s = a, f.stall_after_s = b;
      else if (name == "disconnect")
        f.disconnect_after_s = a;
      else
        throw UsageError("--faults: unknown fault '" + name + "'");
    } catch (const std::invalid_argument&) {
      throw UsageError("--faults: '" + item + "' needs a number");
    }
  }
  return f;
}

}  // namespace

const char* const kEmulateUsage =
    R"(usage: handlab emulate [--rate HZ] [--seed N] [--stations N] [--flip P] [--faults LIST]
                       [--baud N]

Emulates a Polhemus Liberty on a pseudo-terminal and prints its path (/dev/pts/N) as the first
line of standard output; point the driver, or any other Liberty software, at it. It speaks the
Liberty command set byte for byte (binary and ASCII output, ^U, ^V, error records) with a
simulated hand, until SIGINT or SIGTERM.

  --rate HZ      frame rate, 240 or 120 (default 240; R3/R4 change it)
  --seed N       seed of the simulated hand and its noise (default 1)
  --stations N   active stations 1..16 (default 16)
  --flip P       probability that a sample is sent as -q (default 0.2)
  --faults LIST  comma-separated: drop=P, corrupt=P, error=P (real-time error byte),
                 missing=STATION@SECONDS, stall=SECONDS@SECONDS, disconnect=SECONDS
  --baud N       send at most N / 10 bytes a second, as a serial line at N baud would; frames
                 the line cannot carry fill a 4 KiB device buffer, then are lost (default: as
                 fast as the host reads)
)";

int emulate_command(std::span<char* const> argv, std::ostream& out, std::ostream& err) {
  const Args a =
      parse_args(argv, {"--rate", "--seed", "--stations", "--flip", "--faults", "--baud"}, {});
  if (!a.positional.empty()) throw UsageError("unexpected argument '" + a.positional[0] + "'");
  liberty::EmulatorOptions o;
  o.rate_hz = a.number("--rate", 240.0);
  if (o.rate_hz != 240.0 && o.rate_hz != 120.0) throw UsageError("--rate must be 240 or 120");
  o.seed = static_cast<std::uint64_t>(a.integer("--seed", 1));
  o.stations = a.integer("--stations", 16);
  if (o.stations < 1 || o.stations > 16) throw UsageError("--stations must be 1..16");
  o.motion.flip_probability = a.number("--flip", 0.2);
  o.faults = parse_faults(a.get("--faults", ""));
  o.baud = a.integer("--baud", 0);
  if (o.baud < 0 || o.baud > 4'000'000) throw UsageError("--baud must be 0..4000000");
  o.target = analysis::default_target(o.seed);

  liberty::EmulatorPort port(o);
  g_port = &port;
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
  out << port.path() << std::endl;
  err << "handlab emulate: Liberty on " << port.path() << ", " << o.rate_hz << " Hz, " << o.stations
      << " stations\n";
  port.run();
  g_port = nullptr;
  err << "handlab emulate: stopped after " << port.frames() << " frames";
  if (o.baud) err << ", " << port.overrun_frames() << " lost to the " << o.baud << " baud line";
  err << "\n";
  return kExitOk;
}

}  // namespace handlab::server::detail
