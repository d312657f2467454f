#pragma once
// What acquisition needs from a tracker, whatever it is (Liberty driver, simulator, replay,
// network bridge): a source of frames. Declared here, implemented in server/acquisition.
#include <handlab/analysis/quaternion.h>
#include <handlab/analysis/simulator.h>

#include <array>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <nlohmann/json_fwd.hpp>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>

namespace handlab::api {

// What a tracker configuration (schemas/tracker.schema.json) names in "kind".
enum class TrackerKind { simulated, liberty, replay, network };
// The kind of configuration `config`, its one reading: InputError (source "tracker
// configuration", field "/kind") when "kind" is missing, not a string or none of the four.
TrackerKind tracker_kind(const nlohmann::json& config);
// "simulated", "liberty", "replay", "network": the name tracker_kind reads.
std::string_view to_string(TrackerKind kind);

// One frame: every active station's sample with the same device frame counter.
struct TrackerFrame {
  std::uint32_t frame_counter = 0;
  std::uint32_t dropped_before = 0;      // device frames lost between the previous frame and this
  double device_time_s = 0.0;            // the device's timestamp
  double host_time_s = 0.0;              // steady clock when the frame was complete on the host
  std::array<bool, 16> present{};        // station s+1 reported in this frame
  std::array<std::uint8_t, 16> error{};  // device error byte per station (0: none)
  // (w, x, y, z), as the device sent it; identity where the station is absent
  std::array<analysis::Quat, 16> q = [] {
    std::array<analysis::Quat, 16> a;
    a.fill(analysis::identity());
    return a;
  }();
  bool has_position = false;
  std::array<std::array<double, 3>, 16> position{};  // cm
};

// Whether station s's sample is one import would take (SPEC §2): a unit quaternion within
// 1e-3, finite, and a finite position. A present sample that is not is a damaged record.
inline bool sound_sample(const TrackerFrame& f, std::size_t s) {
  if (!analysis::checked_unit(f.q[s])) return false;
  if (!f.has_position) return true;
  for (double v : f.position[s])
    if (!std::isfinite(v)) return false;
  return true;
}

inline constexpr std::string_view kBoresightCue = "boresight";

// What the participant is asked to do next. A simulated hand performs it; a replay plays the
// recording of it; a real tracker ignores it (the participant does it).
struct Cue {
  // `movement` of the cue before a boresight window: hold the flat start posture still.
  std::string movement;
  int repetition = 1;
  analysis::Posture target{};  // joint angles of the movement's target posture
};

struct TrackerStatus {
  bool connected = false;
  std::string description;  // e.g. the WhoAmI text
  std::string transport;    // what a device is reached over: "serial" or "usb"; empty otherwise
  std::string link;         // its device: "/dev/ttyUSB0", "usb:1-4 (Liberty HS)"
  double rate_hz = 0.0;
  std::uint16_t active_stations = 0;  // bit s = station s+1
  std::uint64_t frames = 0;
  std::uint64_t dropped_frames = 0;  // from frame-counter gaps
  std::uint64_t resync_events = 0;
  std::uint64_t device_errors = 0;
  std::uint64_t damaged_records = 0;  // records refused: a frame count that disagreed or leapt
};

// Thrown by a source that cannot deliver what its configuration asks (e.g. more bytes a second
// than its line carries): trying again will not help, configuring it anew may.
struct SourceRefused : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// Thrown by a source whose device is not there: unplugged, hung up, not plugged in yet. The feed
// shows it 'disconnected' and keeps trying with back-off until the device is back.
struct SourceGone : std::runtime_error {
  using std::runtime_error::runtime_error;
};

class TrackerSource {
 public:
  virtual ~TrackerSource() = default;
  // The next complete frame, waiting at most `timeout`; nullopt on time-out.
  // Throws std::runtime_error when the device is gone.
  virtual std::optional<TrackerFrame> next(std::chrono::milliseconds timeout) = 0;
  virtual TrackerStatus status() const = 0;
  virtual void cue(const Cue&) {}
};

}  // namespace handlab::api
