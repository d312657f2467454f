#include <handlab/analysis/random.h>
#include <handlab/server/acquisition/liberty_emulator.h>

#include <cctype>

namespace handlab::server::liberty {
namespace {

constexpr char kCtrlB = 0x02, kCtrlU = 0x15, kCtrlV = 0x16, kCtrlY = 0x19;

void append(std::vector<std::uint8_t>& out, const std::string& s) {
  out.insert(out.end(), s.begin(), s.end());
}

}  // namespace

LibertyEmulator::LibertyEmulator(EmulatorOptions options)
    : options_(std::move(options)),
      hand_(analysis::simulated_participant(options_.seed, options_.motion)),
      rate_hz_(options_.rate_hz) {}

bool LibertyEmulator::disconnected(double now_s) const {
  return options_.faults.disconnect_after_s >= 0.0 && now_s >= options_.faults.disconnect_after_s;
}

std::array<analysis::Quat, analysis::kStations> LibertyEmulator::truth(std::uint32_t frame) const {
  return analysis::sensor_frame(options_.target, hand_, options_.motion, frame_time(frame),
                                options_.seed, frame);
}

std::vector<std::uint8_t> LibertyEmulator::receive(std::span<const std::uint8_t> bytes,
                                                   double now_s) {
  std::vector<std::uint8_t> out;
  if (disconnected(now_s)) return out;
  for (const std::uint8_t b : bytes) {
    const bool after_bare_p = swallow_cr_;
    swallow_cr_ = false;
    if (b == '\n') continue;
    if (b == '\r') {
      if (after_bare_p) continue;  // the CR some drivers send after a bare P
      command(line_, now_s, out);
      line_.clear();
    } else if ((b == 'P' || b == 'p') && line_.empty()) {  // acted on at once (§2)
      command("P", now_s, out);
      swallow_cr_ = true;
    } else {
      line_ += static_cast<char>(b);
    }
  }
  return out;
}

void LibertyEmulator::command(const std::string& c, double now_s, std::vector<std::uint8_t>& out) {
  if (c.empty()) return error_reply(c, out);  // the CR link probe: "invalid command"
  const char letter = static_cast<char>(std::toupper(static_cast<unsigned char>(c[0])));
  const std::string arg = c.substr(1);
  switch (letter) {
    case 'P':
      continuous_ = false;
      emit_frame(now_s, out);
      return;
    case 'C':
      continuous_ = true;
      next_frame_s_ = now_s;
      return;
    case 'F':
      if (arg != "0" && arg != "1") return error_reply(c, out);
      binary_ = arg == "1";
      return;
    case 'U':
      if (arg != "0" && arg != "1") return error_reply(c, out);
      metric_ = arg == "1";
      return;
    case 'O': {
      const auto comma = arg.find(',');
      const auto items =
          comma == std::string::npos ? std::nullopt : parse_output_list(arg.substr(comma + 1));
      if (!items) return error_reply(c, out);
      items_ = *items;  // one list for every station (per-station lists are not modelled)
      return;
    }
    case 'R':
      if (arg == "3")
        rate_hz_ = 120.0;
      else if (arg == "4")
        rate_hz_ = 240.0;
      else
        return error_reply(c, out);
      return;
    case 'Q':
    case 'T':
      frame_ = 0;
      clock_zero_ = now_s;
      next_frame_s_ = now_s;
      return;
    case 'H':
    case 'B':
    case 'X':
    case 'Y':
    case '@':
    case kCtrlB:
      return;       // accepted; hemisphere, boresight, filters and buffering are not modelled
    case kCtrlU: {  // station map: header + uint16 detected + uint16 active
      Record r;
      r.station = 0;
      r.command = kCommandStationMap;
      std::vector<std::uint8_t> rec = encode(r, {Item::timestamp});
      const std::uint16_t mask = static_cast<std::uint16_t>((1u << options_.stations) - 1u);
      rec[8] = rec[10] = static_cast<std::uint8_t>(mask & 0xFF);
      rec[9] = rec[11] = static_cast<std::uint8_t>(mask >> 8);
      out.insert(out.end(), rec.begin(), rec.end());
      return;
    }
    case kCtrlV:
      append(out, "0  Polhemus Liberty (HandLab emulator), " + std::to_string(options_.stations) +
                      " stations, " + std::to_string(static_cast<int>(rate_hz_)) + " Hz\r\n");
      return;
    case kCtrlY:
      *this = LibertyEmulator(options_);
      return;
    default:
      return error_reply(c, out);
  }
}

void LibertyEmulator::error_reply(const std::string& c, std::vector<std::uint8_t>& out) {
  if (binary_) {
    Record r;
    r.station = 1;
    r.command = c.empty() ? '\r' : static_cast<std::uint8_t>(c[0]);
    r.error = 1;  // invalid command
    const auto rec = encode(r, {});
    out.insert(out.end(), rec.begin(), rec.end());
  } else {
    append(out, "01 Invalid Command\r\n");
  }
}

void LibertyEmulator::emit_frame(double now_s, std::vector<std::uint8_t>& out) {
  const std::uint32_t frame = frame_++;
  const Faults& f = options_.faults;
  analysis::Random rng(analysis::mix_seed(options_.seed ^ analysis::mix_seed(frame + 0x5eed)));
  if (rng.uniform() < f.drop_probability) return;
  const auto q = truth(frame);
  const double unit = metric_ ? 2.54 : 1.0;
  for (int st = 1; st <= options_.stations; ++st) {
    if (st == f.missing_station && now_s >= f.missing_after_s) continue;
    Record r;
    r.station = st;
    r.command = continuous_ ? kCommandContinuous : kCommandSingle;
    if (rng.uniform() < f.error_probability) r.error = 'A';
    const auto& s = q[static_cast<std::size_t>(st - 1)];
    r.quaternion = std::array<float, 4>{static_cast<float>(s[0]), static_cast<float>(s[1]),
                                        static_cast<float>(s[2]), static_cast<float>(s[3])};
    r.position =
        std::array<float, 3>{static_cast<float>((10.0 + st) * unit),
                             static_cast<float>(0.5 * st * unit), static_cast<float>(-5.0 * unit)};
    r.timestamp_ms = static_cast<std::uint32_t>((now_s - clock_zero_) * 1000.0);
    r.frame_count = frame;
    if (binary_) {
      std::vector<std::uint8_t> rec = encode(r, items_);
      if (rng.uniform() < f.corrupt_probability)
        rec[static_cast<std::size_t>(rng.uniform() * static_cast<double>(rec.size()))] ^= 0x5A;
      out.insert(out.end(), rec.begin(), rec.end());
    } else {
      append(out, format_ascii(r, items_));
    }
  }
}

std::vector<std::uint8_t> LibertyEmulator::advance(double now_s) {
  std::vector<std::uint8_t> out;
  if (!continuous_ || disconnected(now_s)) return out;
  const Faults& f = options_.faults;
  const double period = 1.0 / rate_hz_;
  while (next_frame_s_ <= now_s) {
    const double t = next_frame_s_;
    if (f.stall_after_s >= 0.0 && t >= f.stall_after_s && t < f.stall_after_s + f.stall_s)
      ++frame_;  // measured but never sent
    else
      emit_frame(t, out);
    next_frame_s_ += period;
  }
  return out;
}

}  // namespace handlab::server::liberty
