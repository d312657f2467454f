#include "tracker_feed.h"

#include <handlab/api/errors.h>
#include <handlab/server/acquisition/liberty_driver.h>
#include <handlab/server/acquisition/simulated_tracker.h>

#include <cmath>
#include <sstream>

namespace handlab::server::acquisition {

using nlohmann::json;

namespace {

std::uint16_t preamble(const std::string& two) {
  return static_cast<std::uint16_t>(static_cast<unsigned char>(two[0]) |
                                    static_cast<unsigned char>(two[1]) << 8);
}

}  // namespace

std::unique_ptr<Feed> make_feed(const std::string& name, api::TrackerKind kind, const json& c,
                                storage::Id session, double rate_hz, const std::string& db_path,
                                std::chrono::milliseconds idle,
                                std::shared_ptr<NetworkSource>& network) {
  FeedOptions o;
  o.idle = idle;
  o.rate_hz = rate_hz;
  o.device_rate_hz = rate_hz;
  SourceFactory factory;
  switch (kind) {
    case api::TrackerKind::simulated: {
      SimulatedTrackerOptions s;
      s.seed = c.value("seed", static_cast<std::uint64_t>(session));  // a participant a session
      s.rate_hz = c.value("rate_hz", rate_hz);
      s.speed = c.value("speed", 1.0);
      o.device_rate_hz = s.rate_hz;
      o.description = "simulated tracker '" + name + "' (seed " + std::to_string(s.seed) + ")";
      o.tracking_system = "HandLab simulated tracker";
      factory = [s] { return std::make_shared<SimulatedTracker>(s); };
      break;
    }
    case api::TrackerKind::liberty: {
      liberty::DriverOptions d;
      d.device = c.at("device").get<std::string>();
      if (c.contains("baud")) d.baud = c.at("baud").get<int>();
      d.rate_hz = c.value("device_rate_hz", 240.0);
      d.rate_command = d.rate_hz == 120.0 ? 3 : 4;
      d.drain = std::chrono::milliseconds(c.value("drain_ms", 300));
      d.reply = std::chrono::milliseconds(c.value("reply_ms", 1000));
      d.ascii = c.value("format", "binary") == "ascii";
      d.max_counter_jump = c.value("max_counter_jump", d.max_counter_jump);
      if (c.contains("idle_s"))
        o.idle = std::chrono::milliseconds(std::llround(c.at("idle_s").get<double>() * 1000));
      if (c.contains("preambles")) {
        d.codec.preambles.clear();
        for (const auto& p : c.at("preambles")) d.codec.preambles.push_back(preamble(p));
      }
      o.device_rate_hz = d.rate_hz;
      o.description = "liberty '" + name + "' on " + d.device;
      o.tracking_system = "Polhemus Liberty";
      factory = [d] { return std::make_shared<liberty::LibertyDriver>(d); };
      break;
    }
    case api::TrackerKind::replay: {
      const auto from = c.at("session").get<storage::Id>();
      const double speed = c.value("speed", 1.0);
      o.description = "replay '" + name + "' of session " + std::to_string(from);
      o.tracking_system = "HandLab replay of session " + std::to_string(from);
      o.stall = std::chrono::milliseconds(0);  // idle between cues
      factory = [db_path, from, speed] {
        return std::make_shared<ReplaySource>(db_path, from, speed);
      };
      break;
    }
    case api::TrackerKind::network:
      o.device_rate_hz = c.value("rate_hz", rate_hz);
      o.description = "network source '" + name + "'";
      o.tracking_system = "network bridge '" + name + "'";
      o.stall = std::chrono::milliseconds(0);  // the bridge sends when it has frames
      network = std::make_shared<NetworkSource>(o.device_rate_hz);
      factory = [network] { return network; };
      break;
  }
  if (rate_hz > o.device_rate_hz) {  // the feed can keep fewer frames than come, not more
    std::ostringstream why;
    why << "tracker '" << name << "' delivers " << o.device_rate_hz
        << " Hz, less than the protocol's " << rate_hz
        << " Hz: lower the protocol's rate_hz or raise the tracker's rate";
    throw api::Conflict(why.str());
  }
  return std::make_unique<Feed>(std::move(factory), o);
}

}  // namespace handlab::server::acquisition
