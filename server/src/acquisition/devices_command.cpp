// `handlab devices`: the devices a Liberty may be on, and whether this user may open them.
#include <handlab/server/acquisition/liberty_transport.h>

#include <algorithm>
#include <array>
#include <nlohmann/json.hpp>
#include <stdexcept>

#include "../command_impl.h"

namespace handlab::server::detail {

const char* const kDevicesUsage =
    R"(usage: handlab devices [--json]

Lists the devices a Polhemus Liberty may be on: units on USB (vendor 0x0F44), with their product
id, place (BUS-PORT, for "device": "usb:BUS-PORT"), serial string and firmware state, and serial
lines (built-in ports, USB serial adapters, with a stable /dev/serial/by-id name where udev made
one). ACCESS says whether this user may open each, and what to do if not. A serial line is listed
whatever is wired to it. Exits 0, also when none is found. --json prints a JSON array instead.
)";

int devices_command(std::span<char* const> argv, std::ostream& out, std::ostream& err) {
  const Args a = parse_args(argv, {}, {"--json"});
  if (!a.positional.empty()) throw UsageError("unexpected argument '" + a.positional[0] + "'");
  std::vector<liberty::SeenDevice> seen;
  try {
    seen = liberty::usb_devices();
  } catch (const std::runtime_error& e) {  // no USB on this machine: the serial lines still count
    err << "handlab devices: USB not listed: " << e.what() << '\n';
  }
  const auto serial = liberty::serial_devices();
  seen.insert(seen.end(), serial.begin(), serial.end());

  if (a.has("--json")) {
    nlohmann::json list = nlohmann::json::array();
    for (const auto& d : seen)
      list.push_back({{"device", d.device},
                      {"kind", d.kind},
                      {"usb_id", d.usb_id},
                      {"place", d.place},
                      {"model", d.model},
                      {"serial", d.serial},
                      {"firmware", d.firmware},
                      {"access", d.access}});
    out << list.dump(2) << '\n';
  } else if (seen.empty()) {
    out << "no device found: no Polhemus unit on USB (vendor 0x0F44) and no serial line "
           "(/dev/ttyS*, /dev/ttyUSB*, /dev/ttyACM*)\n";
  } else {
    using Row = std::array<std::string, 8>;
    std::vector<Row> rows{
        {"DEVICE", "KIND", "USB ID", "PLACE", "MODEL", "SERIAL", "FIRMWARE", "ACCESS"}};
    const auto or_dash = [](const std::string& s) { return s.empty() ? std::string("-") : s; };
    for (const auto& d : seen)
      rows.push_back({d.device, d.kind, or_dash(d.usb_id), or_dash(d.place), or_dash(d.model),
                      or_dash(d.serial), or_dash(d.firmware), d.access});
    std::array<std::size_t, 8> widths{};
    for (const auto& r : rows)
      for (std::size_t c = 0; c < r.size(); ++c) widths[c] = std::max(widths[c], r[c].size());
    for (const auto& r : rows) {
      std::string line;
      for (std::size_t c = 0; c < r.size(); ++c)
        line += c + 1 < r.size() ? r[c] + std::string(widths[c] - r[c].size() + 2, ' ') : r[c];
      out << line << '\n';
    }
  }
  return kExitOk;
}

}  // namespace handlab::server::detail
