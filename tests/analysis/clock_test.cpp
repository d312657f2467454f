// A recording's clock line and dropped frames, on series built with known answers.
#include <gtest/gtest.h>
#include <handlab/analysis/clock.h>

#include <cstdint>
#include <vector>

namespace handlab::analysis {
namespace {

// n frames at 100 Hz of host time from host0, the device clock running (1 + ppm·1e-6) as fast
// and starting offset_s away from the host's.
struct ClockSeries {
  std::vector<double> device, host;
};
ClockSeries clock_series(int n, double host0, double ppm, double offset_s) {
  ClockSeries s;
  for (int i = 0; i < n; ++i) {
    const double h = host0 + 0.01 * i;
    s.host.push_back(h);
    s.device.push_back(host0 + offset_s + (h - host0) * (1 + ppm * 1e-6));
  }
  return s;
}

TEST(MeasureClock, AnExactLineGivesItsSlopeAndOffset) {
  const ClockSeries s = clock_series(500, 1000.0, 250.0, -3.5);
  const ClockMeasure m = measure_clock(s.device, s.host);
  ASSERT_TRUE(m.rate_hz && m.offset_s && m.drift_ppm);
  // 499 intervals over 4.99 s of host time, stretched by the device clock's 250 ppm.
  EXPECT_NEAR(*m.rate_hz, 100.0 / (1 + 250e-6), 1e-9);
  EXPECT_NEAR(*m.drift_ppm, 250.0, 1e-4);  // rounding of 1000 s host times: ~1e-13 in the slope
  EXPECT_NEAR(*m.offset_s, -3.5, 1e-9);
}

TEST(MeasureClock, ZeroMeanJitterLeavesTheLine) {
  // ±1 ms alternating on the device times, but the middle frame's: the jitter sums to zero and
  // is symmetric about the middle (so uncorrelated with host time), and the least-squares line
  // is that of the exact series.
  ClockSeries s = clock_series(101, 0.0, -40.0, 2.0);
  for (std::size_t i = 0; i < s.device.size(); ++i)
    if (i != 50) s.device[i] += i % 2 == 0 ? 1e-3 : -1e-3;
  const ClockMeasure m = measure_clock(s.device, s.host);
  ASSERT_TRUE(m.offset_s && m.drift_ppm);
  EXPECT_NEAR(*m.drift_ppm, -40.0, 1e-6);
  EXPECT_NEAR(*m.offset_s, 2.0, 1e-9);
}

TEST(MeasureClock, TooFewOrDegenerateFramesLeaveValuesUnset) {
  const std::vector<double> none;
  const ClockMeasure empty = measure_clock(none, none);
  EXPECT_FALSE(empty.rate_hz || empty.offset_s || empty.drift_ppm);

  const std::vector<double> one{5.0};
  EXPECT_FALSE(measure_clock(one, one).rate_hz);

  const std::vector<double> two_device{1.0, 1.5}, two_host{7.0, 7.5};
  const ClockMeasure two = measure_clock(two_device, two_host);
  ASSERT_TRUE(two.rate_hz);
  EXPECT_DOUBLE_EQ(*two.rate_hz, 2.0);
  EXPECT_FALSE(two.offset_s || two.drift_ppm);  // a line needs three frames

  const std::vector<double> still{3.0, 3.0, 3.0}, host3{1.0, 2.0, 3.0};
  const ClockMeasure stopped = measure_clock(still, host3);
  EXPECT_FALSE(stopped.rate_hz);  // device time does not advance
  ASSERT_TRUE(stopped.drift_ppm);
  EXPECT_NEAR(*stopped.drift_ppm, -1e6, 1e-6);  // slope 0

  const std::vector<double> device3{0.0, 0.1, 0.2}, same_host{4.0, 4.0, 4.0};
  const ClockMeasure flat_host = measure_clock(device3, same_host);
  EXPECT_TRUE(flat_host.rate_hz);
  EXPECT_FALSE(flat_host.offset_s || flat_host.drift_ppm);  // no spread of host time

  const std::vector<double> short_host{0.0, 0.1};
  const ClockMeasure mismatched = measure_clock(device3, short_host);
  EXPECT_TRUE(mismatched.rate_hz);
  EXPECT_FALSE(mismatched.offset_s || mismatched.drift_ppm);
}

TEST(DroppedFrames, CountsCounterGapsBeyondOne) {
  std::vector<std::uint32_t> counters;
  std::vector<double> t;
  for (std::uint32_t c = 0; c < 30; ++c) {
    if (c == 7 || c == 8 || c == 9 || c == 20) continue;
    counters.push_back(c);
    t.push_back(c / 100.0);
  }
  EXPECT_EQ(dropped_frames(counters, t, 100.0), 4);
  EXPECT_EQ(dropped_frames(counters, t, std::nullopt), 4);
}

TEST(DroppedFrames, ADecimationsStepIsNoLoss) {
  // A 200 Hz device kept every second frame for 100 Hz; counters 20 to 29 lost: the gap from 18
  // to 30 is 12 counts, 2 of them the decimation's step.
  std::vector<std::uint32_t> counters;
  std::vector<double> t;
  for (std::uint32_t c = 0; c < 200; c += 2) {
    if (c >= 20 && c < 30) continue;
    counters.push_back(c);
    t.push_back(c / 200.0);
  }
  EXPECT_EQ(dropped_frames(counters, t, 100.0), 10);
  EXPECT_EQ(dropped_frames(counters, t, 200.0), 10 + 94);  // undecimated, every gap of 2 loses 1
}

TEST(DroppedFrames, FewerThanTwoFramesOrNoTimeSpanDropNothing) {
  const std::vector<std::uint32_t> one{5}, two{0, 9};
  const std::vector<double> t1{0.0}, t2{1.0, 1.0};
  EXPECT_EQ(dropped_frames(one, t1, 100.0), 0);
  EXPECT_EQ(dropped_frames(two, t2, 100.0), 0);
  EXPECT_EQ(dropped_frames({}, {}, 100.0), 0);
}

}  // namespace
}  // namespace handlab::analysis
