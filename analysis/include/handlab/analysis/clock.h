#pragma once
// A recording's device clock against the host's, and the frames its counter says were lost.
#include <cstdint>
#include <optional>
#include <span>

namespace handlab::analysis {

// A recording's measured rate and its device clock against the host's. Times in seconds, one
// pair per frame, in frame order.
struct ClockMeasure {
  std::optional<double> rate_hz;    // frames per second of device time: (n − 1) / span
  std::optional<double> offset_s;   // device − host at the first frame, on the fitted line
  std::optional<double> drift_ppm;  // the line's slope as parts per million away from 1
};

// rate_hz is set for at least two frames whose device times increase overall. offset_s and
// drift_ppm come from the least-squares line of device time on host time (ordinary least
// squares: slope b = Sxy / Sxx, intercept through the means) and are set for at least three
// frames, host.size() == device.size() and host times that are not all equal.
ClockMeasure measure_clock(std::span<const double> device, std::span<const double> host);

// Frames lost by a recording, from its device frame counters (one per kept frame, in frame
// order) and device times (seconds): the sum over consecutive kept frames of the counter gap
// beyond the step a decimation from the device's rate to nominal_rate_hz leaves. The device's
// rate is measured on the counters (counter span / time span); decimated from it, kept frames
// are up to ceil(device rate / nominal rate) counts apart (1 when nominal_rate_hz is unset).
// 0 for fewer than two frames or a time span that is not positive; counters.size() must equal
// device_time.size().
std::int64_t dropped_frames(std::span<const std::uint32_t> counters,
                            std::span<const double> device_time,
                            std::optional<double> nominal_rate_hz);

}  // namespace handlab::analysis
