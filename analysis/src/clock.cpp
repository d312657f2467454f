#include <handlab/analysis/clock.h>

#include <algorithm>
#include <cmath>

namespace handlab::analysis {

ClockMeasure measure_clock(std::span<const double> device, std::span<const double> host) {
  ClockMeasure m;
  const std::size_t n = device.size();
  if (n >= 2 && device.back() > device.front())
    m.rate_hz = static_cast<double>(n - 1) / (device.back() - device.front());
  if (n < 3 || host.size() != n) return m;
  double mh = 0, md = 0;
  for (std::size_t i = 0; i < n; ++i) mh += host[i], md += device[i];
  mh /= static_cast<double>(n);
  md /= static_cast<double>(n);
  double sxy = 0, sxx = 0;
  for (std::size_t i = 0; i < n; ++i) {
    sxy += (host[i] - mh) * (device[i] - md);
    sxx += (host[i] - mh) * (host[i] - mh);
  }
  if (!(sxx > 0)) return m;
  const double b = sxy / sxx;
  m.drift_ppm = (b - 1.0) * 1e6;
  m.offset_s = md + b * (host.front() - mh) - host.front();
  return m;
}

std::int64_t dropped_frames(std::span<const std::uint32_t> counters,
                            std::span<const double> device_time,
                            std::optional<double> nominal_rate_hz) {
  const std::size_t n = counters.size();
  if (n < 2 || device_time.size() != n) return 0;
  const double span_s = device_time.back() - device_time.front();
  if (!(span_s > 0)) return 0;
  const double device_hz = static_cast<double>(counters.back() - counters.front()) / span_s;
  const double ratio = nominal_rate_hz ? device_hz / *nominal_rate_hz : 1.0;
  const auto step = static_cast<std::int64_t>(std::max(1.0, std::ceil(ratio - 0.01)));
  std::int64_t dropped = 0;
  for (std::size_t f = 1; f < n; ++f) {
    const std::int64_t gap = static_cast<std::int64_t>(counters[f]) - counters[f - 1];
    dropped += std::max<std::int64_t>(0, gap - step);
  }
  return dropped;
}

}  // namespace handlab::analysis
